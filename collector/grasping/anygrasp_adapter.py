"""AnyGrasp SDK adapter: the licensed detector behind the same ``get_grasp`` call.

The official SDK (graspnet/anygrasp_sdk, licence-bound, CUDA + MinkowskiEngine) is used as::

    from gsnet import AnyGrasp            # grasp_detection/gsnet.so
    anygrasp = AnyGrasp(cfg)              # cfg: checkpoint_path, max_gripper_width,
    anygrasp.load_net()                   #      gripper_height, top_down_grasp, debug
    gg, cloud = anygrasp.get_grasp(points, colors, lims=lims, apply_object_mask=True,
                                   dense_grasp=False, collision_detection=True)

Newer builds expose a factory instead: ``create_detector(cfg)`` (module ``gsnet`` or
``anygrasp_sdk``) returning an object with the same ``get_grasp``. :class:`AnyGraspAdapter`
tries, in order, ``gsnet.AnyGrasp``, ``gsnet.create_detector``,
``anygrasp_sdk.AnyGrasp``, ``anygrasp_sdk.create_detector``. Its result (a graspnetAPI
``GraspGroup``, anything with ``grasp_group_array``, or an ``(N, 17)`` array) is converted
to our :class:`~collector.grasping.graspgroup.GraspGroup`. The SDK returns ``gg = None``
when it finds nothing; that becomes an empty group.
"""

from __future__ import annotations

import importlib
import logging
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from collector.grasping.graspgroup import GraspGroup, GraspGroupError

log = logging.getLogger("collector.grasping")

SDK_MODULES = ("gsnet", "anygrasp_sdk")
INSTALL_HINT = (
    "the AnyGrasp SDK is not installed: request a licence and follow "
    "https://github.com/graspnet/anygrasp_sdk (build MinkowskiEngine, copy gsnet.*.so and "
    "lib_cxx.*.so for your Python into the path, put the licence folder and checkpoint in "
    "place), set SOFTGRASP_ANYGRASP_CHECKPOINT to the checkpoint, or use "
    "SOFTGRASP_PROPOSER=builtin"
)


class AnyGraspUnavailable(RuntimeError):
    """The AnyGrasp SDK (``gsnet`` / ``anygrasp_sdk``) cannot be imported or started."""


def _find_sdk() -> tuple[str, Any, str]:
    """(module name, module, entry point name) of the first importable SDK."""
    errors = []
    for name in SDK_MODULES:
        try:
            mod = importlib.import_module(name)
        except ImportError as exc:
            errors.append(f"{name}: {exc}")
            continue
        for entry in ("AnyGrasp", "create_detector"):
            if callable(getattr(mod, entry, None)):
                return name, mod, entry
        errors.append(f"{name}: has neither AnyGrasp nor create_detector")
    raise AnyGraspUnavailable(f"{INSTALL_HINT} ({'; '.join(errors)})")


def sdk_available() -> bool:
    try:
        _find_sdk()
    except AnyGraspUnavailable:
        return False
    return True


def to_graspgroup(result: Any) -> GraspGroup:
    """Our GraspGroup from the SDK's (graspnetAPI GraspGroup, array-like, or None)."""
    if result is None:
        return GraspGroup()
    if isinstance(result, GraspGroup):
        return result.copy()
    arr = getattr(result, "grasp_group_array", result)
    try:
        return GraspGroup(np.asarray(arr, dtype=np.float64))
    except (GraspGroupError, TypeError, ValueError) as exc:
        raise AnyGraspUnavailable(f"AnyGrasp returned an unexpected grasp array: {exc}") from None


class AnyGraspAdapter:
    """``get_grasp`` routed to the AnyGrasp SDK; raises :class:`AnyGraspUnavailable` if absent.

    ``checkpoint_path``: the SDK checkpoint (``SOFTGRASP_ANYGRASP_CHECKPOINT``);
    ``max_gripper_width`` (m, SDK default 0.1), ``gripper_height`` (0.03),
    ``top_down_grasp``, ``debug`` go into the SDK's ``cfg`` namespace unchanged.
    """

    name = "anygrasp"

    def __init__(
        self,
        checkpoint_path: str | Path | None = None,
        max_gripper_width: float = 0.1,
        gripper_height: float = 0.03,
        top_down_grasp: bool = False,
        debug: bool = False,
    ) -> None:
        self.module_name, module, entry = _find_sdk()
        if checkpoint_path is None:
            raise AnyGraspUnavailable(
                "AnyGrasp needs a checkpoint: set SOFTGRASP_ANYGRASP_CHECKPOINT "
                "(anygrasp_checkpoint) to the SDK's checkpoint_detection.tar"
            )
        ckpt = Path(checkpoint_path)
        if not ckpt.exists():
            raise AnyGraspUnavailable(f"anygrasp_checkpoint: {ckpt} does not exist")
        self.cfg = SimpleNamespace(
            checkpoint_path=str(ckpt),
            max_gripper_width=float(max(0.0, min(0.1, max_gripper_width))),
            gripper_height=float(gripper_height),
            top_down_grasp=bool(top_down_grasp),
            debug=bool(debug),
        )
        self.entry = entry
        try:
            if entry == "AnyGrasp":
                self._net = module.AnyGrasp(self.cfg)
                self._net.load_net()
            else:
                self._net = module.create_detector(self.cfg)
        except Exception as exc:  # licence / CUDA errors surface here
            raise AnyGraspUnavailable(
                f"AnyGrasp SDK ({self.module_name}.{entry}) failed to start: {exc}"
            ) from exc

    def get_grasp(
        self,
        points: np.ndarray,
        colors: np.ndarray | None = None,
        lims: list[float] | tuple[float, ...] | None = None,
        apply_object_mask: bool = True,
        dense_grasp: bool = False,
        collision_detection: bool = True,
        **_ignored: Any,
    ) -> tuple[GraspGroup, Any]:
        """Same contract as the built-in detector; points float32 (N,3) m, colours float32 [0,1]."""
        pts = np.ascontiguousarray(points, dtype=np.float32)
        cols = (
            np.zeros_like(pts)
            if colors is None
            else np.ascontiguousarray(colors, dtype=np.float32)
        )
        if cols.size and cols.max() > 1.0:
            cols = cols / np.float32(255.0)
        out = self._net.get_grasp(
            pts,
            cols,
            lims=list(lims) if lims is not None else None,
            apply_object_mask=apply_object_mask,
            dense_grasp=dense_grasp,
            collision_detection=collision_detection,
        )
        if isinstance(out, tuple):
            gg_raw, cloud = out[0], (out[1] if len(out) > 1 else None)
        else:
            gg_raw, cloud = out, None
        gg = to_graspgroup(gg_raw)
        if len(gg) == 0:
            log.info("anygrasp: no grasps returned")
        return gg, cloud
