"""Rigid grasp proposers behind AnyGrasp's interface (DESIGN §3, §6).

* :class:`GraspGroup` — graspnetAPI's 17-float rows in numpy (:mod:`.graspgroup`).
* :func:`get_proposer` — ``"builtin"`` (:class:`~.antipodal.AntipodalDetector`) or
  ``"anygrasp"`` (:class:`~.anygrasp_adapter.AnyGraspAdapter`, needs the licensed SDK);
  both have ``get_grasp(points, colors, lims=None, apply_object_mask=True,
  dense_grasp=False, collision_detection=True) -> (GraspGroup, cloud)``.
* :func:`propose_for_frame` — a captured frame → ranked grasps in its camera frame.
* :mod:`.grippers` — rigid and Fin-ray gripper meshes in the grasp frame.
"""

from __future__ import annotations

import logging
from typing import Any

from collector.grasping.antipodal import AntipodalDetector, DetectorConfig, ProcessedCloud
from collector.grasping.anygrasp_adapter import AnyGraspAdapter, AnyGraspUnavailable
from collector.grasping.graspgroup import Grasp, GraspGroup, GraspGroupError

__all__ = [
    "PROPOSERS",
    "AnyGraspAdapter",
    "AnyGraspUnavailable",
    "AntipodalDetector",
    "DetectorConfig",
    "Grasp",
    "GraspGroup",
    "GraspGroupError",
    "ProcessedCloud",
    "UnknownProposerError",
    "get_proposer",
    "proposer_from_settings",
    "propose_for_frame",
]

log = logging.getLogger("collector.grasping")

PROPOSERS = ("builtin", "anygrasp")


class UnknownProposerError(ValueError):
    """A proposer name other than those in :data:`PROPOSERS`."""


def get_proposer(name: str = "builtin", **kw: Any):
    """A proposer object by name: ``"builtin"`` → :class:`AntipodalDetector(**kw)`,
    ``"anygrasp"`` → :class:`AnyGraspAdapter(**kw)` (raises :class:`AnyGraspUnavailable`
    naming the missing SDK)."""
    if name == "builtin":
        return AntipodalDetector(**kw)
    if name == "anygrasp":
        return AnyGraspAdapter(**kw)
    raise UnknownProposerError(f"proposer: unknown {name!r}; choose one of {', '.join(PROPOSERS)}")


def proposer_from_settings(settings: Any = None):
    """The proposer chosen by ``settings.proposer`` (``SOFTGRASP_PROPOSER``)."""
    name = getattr(settings, "proposer", "builtin") if settings is not None else "builtin"
    if name == "anygrasp":
        return get_proposer("anygrasp", checkpoint_path=getattr(settings, "anygrasp_checkpoint", None))
    return get_proposer(name)


def propose_for_frame(
    frame: Any,
    proposer: Any = None,
    top: int = 20,
    lims: Any = None,
) -> GraspGroup:
    """Ranked grasps for a :class:`~collector.camera.CapturedFrame`, in its camera frame.

    frame → :func:`collector.scene.frame_to_cloud` (crop ``lims``, default
    :data:`collector.scene.DEFAULT_LIMS`, 3 mm voxels) → ``get_grasp(points, colors,
    lims)`` (the built-in detector also gets the table plane implied by ``T_base_camera``
    as a hint, refined on the cloud; it estimates its own PCA normals, which beat
    image-space normals at object contours) → ``nms()`` → ``sort_by_score()`` →
    ``[:top]``. A frame with no usable points gives an empty group (reason logged).
    """
    from collector.scene import DEFAULT_LIMS, frame_to_cloud, table_plane_from_pose

    if top < 0:
        raise ValueError(f"top: must be >= 0, got {top}")
    proposer = proposer if proposer is not None else AntipodalDetector()
    lims = DEFAULT_LIMS if lims is None else lims
    cloud = frame_to_cloud(frame, lims=lims, normals=False)
    if len(cloud) == 0:
        log.warning("propose_for_frame: no valid depth inside lims %s", list(lims))
        return GraspGroup()
    kwargs: dict[str, Any] = {}
    if isinstance(proposer, AntipodalDetector):
        kwargs["table_plane"] = table_plane_from_pose(frame.T_base_camera)
    gg, _ = proposer.get_grasp(cloud.points, cloud.colors, lims=list(lims), **kwargs)
    if len(gg) == 0:
        return gg
    return gg.nms().sort_by_score()[0:top]
