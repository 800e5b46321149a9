"""The automatic operator: makes (rigid, Fin-ray) grasp pairs the way the paper's operators
did, with the Fin-ray simulation as the judge.

For each object: synthetic captures (``make_scene([name], seed)`` → ``render_scene``),
stored through :func:`app.services.create_capture`; ranked proposals through
:func:`app.services.run_proposals`; from each capture, proposals taken alternately from the
top and the bottom of the ranking (high- and low-ranked, as in the paper). For each
proposal the operator tries the adjustments in this order and saves the **first pose that
succeeds in the Fin-ray simulation** as a GraspPair by operator ``auto`` (plus a Trial with
``outcome_source="sim"`` recording the measured success):

1. the rigid pose as is (executed as the proposer planned it, see :func:`normalise_depth`);
2. the rigid pose pushed deeper along its approach, 1…7 cm (1 cm steps);
3. tilt corrected — approach made vertical (top-down), closing axis = the rigid closing axis
   projected on the table plane — finger tips 1…7 cm below the object's top;
4. as 3, re-centred over the object (TCP over the centre of the object's footprint);
5. as 4 with the closing axis turned 90° (the other pair of faces).

The operator sees the object like a human at the station does: its top height and
footprint centre come from the capture's scene (synthetic) — a human reads the same off the
point cloud. Proposals with no successful adjustment are skipped (counted in the report).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from collector.geometry import Pose

DEPTHS_CM = (1, 2, 3, 4, 5, 6, 7)
AUTO_OPERATOR = "auto"
Progress = Callable[[dict[str, Any]], None]


@dataclass
class AutoCollectReport:
    pairs: dict[str, int] = field(default_factory=dict)  # object → pairs saved
    captures: int = 0
    proposals_tried: int = 0
    proposals_skipped: int = 0
    sim_trials: int = 0
    pair_ids: list[int] = field(default_factory=list)
    adjustments: dict[str, int] = field(default_factory=dict)  # kind → count of saved pairs
    cancelled: bool = False

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def normalise_depth(pose: Pose, depth: float) -> Pose:
    """A proposal planned with finger ``depth`` → the same hand placement in the 7-D pose
    convention (tips ``params.TIP_DEPTH`` past the TCP): shift by (depth − TIP_DEPTH) along
    +x. Executing the result with the default tip depth is executing the proposal as planned;
    every saved soft pose uses this convention."""
    from collector.robot import params as P

    d = min(max(float(depth), 0.0), P.MAX_TIP_DEPTH)
    return pose.offset_local((d - P.TIP_DEPTH, 0.0, 0.0))


def object_geometry(spec, name: str) -> tuple[np.ndarray, float]:
    """(footprint centre xy, top z) of ``name`` in the base frame of ``spec``."""
    from collector.objects import get_object

    po = next((o for o in spec.objects if o.name == name), spec.objects[0])
    v = po.pose.transform_points(get_object(po.name).mesh().vertices)
    lo, hi = v.min(axis=0), v.max(axis=0)
    return (lo[:2] + hi[:2]) / 2, float(hi[2])


def top_down_rotation(closing_hint: np.ndarray) -> np.ndarray:
    """Grasp rotation with approach −z (base) and closing = hint projected on the table."""
    y = np.array([closing_hint[0], closing_hint[1], 0.0])
    if np.linalg.norm(y) < 1e-6:
        y = np.array([0.0, 1.0, 0.0])
    y /= np.linalg.norm(y)
    x = np.array([0.0, 0.0, -1.0])
    return np.stack([x, y, np.cross(x, y)], axis=1)


def candidate_poses(
    rigid_cam: Pose, T_base_camera: Pose, centre_xy: np.ndarray, top_z: float
) -> Iterator[tuple[str, Pose]]:
    """The adjustments in the order the operator tries them (module docstring), camera frame."""
    from collector.robot import params as P

    yield "as_is", rigid_cam
    for d in DEPTHS_CM:
        yield f"deeper_{d}cm", rigid_cam.offset_local((d / 100.0, 0.0, 0.0))
    Tc = T_base_camera.inverse()
    G = T_base_camera @ rigid_cam
    R = top_down_rotation(G.closing)
    R90 = top_down_rotation(np.cross([0.0, 0.0, 1.0], R[:, 1]))
    for kind, rot, xy in (
        ("top_down", R, G.xyz[:2]),
        ("top_down_recentred", R, centre_xy),
        ("top_down_recentred_turned", R90, centre_xy),
    ):
        for d in DEPTHS_CM:
            z = top_z - d / 100.0 + P.TIP_DEPTH  # finger tips d cm below the object's top
            yield f"{kind}_{d}cm", Tc @ Pose.from_rt(rot, [xy[0], xy[1], max(z, P.TIP_DEPTH)])


def _auto_operator(ctx):
    from sqlmodel import col, select

    from app.auth import create_operator
    from db.models import Operator

    with ctx.transaction() as s:
        op = s.exec(select(Operator).where(col(Operator.name) == AUTO_OPERATOR)).first()
        if op is None:
            op, _token = create_operator(s, AUTO_OPERATOR, "operator")
            s.flush()
        s.refresh(op)
        s.expunge(op)
    return op


def _proposal_order(n: int) -> list[int]:
    """0, n−1, 1, n−2, …: alternately high- and low-ranked."""
    out, lo, hi = [], 0, n - 1
    while lo <= hi:
        out.append(lo)
        if hi != lo:
            out.append(hi)
        lo, hi = lo + 1, hi - 1
    return out


def auto_collect(
    ctx,
    objects: list[str],
    pairs_per_object: int = 15,
    seed: int = 0,
    proposals_per_capture: int = 2,
    max_captures_per_object: int | None = None,
    progress: Progress | None = None,
    should_cancel: Callable[[], bool] | None = None,
) -> AutoCollectReport:
    """Collect ``pairs_per_object`` pairs for each object; see the module docstring.

    Capture seeds are ``seed·10000 + object_index·1000 + k`` (reproducible).
    ``progress`` gets ``{"object", "pairs", "target", "done", "total", "sim_trials"}``
    after every proposal; ``should_cancel()`` is polled between proposals.
    """
    from app.services import create_capture, create_trial, run_proposals, save_pair
    from collector.camera import make_scene, render_scene
    from collector.objects import get_object
    from collector.robot import simulate_lift

    if pairs_per_object < 1:
        raise ValueError("pairs_per_object: must be ≥ 1")
    for name in objects:
        get_object(name)  # unknown names fail before anything is written
    op = _auto_operator(ctx)
    rep = AutoCollectReport(pairs={n: 0 for n in objects})
    total = pairs_per_object * len(objects)
    max_caps = max_captures_per_object or pairs_per_object * 4
    for oi, name in enumerate(objects):
        for k in range(max_caps):
            if rep.pairs[name] >= pairs_per_object:
                break
            if should_cancel and should_cancel():
                rep.cancelled = True
                return rep
            cseed = seed * 10000 + oi * 1000 + k
            spec = make_scene([name], cseed)
            frame = render_scene(spec)
            capture = create_capture(ctx, op, object_name=name, seed=cseed, frame=frame)
            rep.captures += 1
            props = run_proposals(ctx, capture)
            if not props:
                continue
            centre, top = object_geometry(spec, name)
            taken = 0
            for idx in _proposal_order(len(props)):
                if taken >= proposals_per_capture or rep.pairs[name] >= pairs_per_object:
                    break
                prop = props[idx]
                rep.proposals_tried += 1
                rigid = normalise_depth(Pose.from_array7(prop.pose, "proposal.pose"), prop.depth)
                for kind, cand in candidate_poses(rigid, spec.T_base_camera, centre, top):
                    res = simulate_lift(spec, cand, "finray", seed=cseed)
                    rep.sim_trials += 1
                    if res.success:
                        pair = save_pair(ctx, capture.id, prop.id, cand.to_list(), op)
                        create_trial(
                            ctx, capture.id, cand.to_list(), op, pose_source="manual",
                            gripper="finray", pair_id=pair.id, outcome="success",
                            outcome_source="sim", suggested_outcome="success",
                            measurements={**res.measurements, "adjustment": kind},
                        )
                        rep.pairs[name] += 1
                        rep.pair_ids.append(int(pair.id))
                        key = kind.rsplit("_", 1)[0] if kind.endswith("cm") else kind
                        rep.adjustments[key] = rep.adjustments.get(key, 0) + 1
                        taken += 1
                        break
                else:
                    rep.proposals_skipped += 1
                if progress:
                    progress({"object": name, "pairs": rep.pairs[name], "target": pairs_per_object,
                              "done": sum(rep.pairs.values()), "total": total,
                              "sim_trials": rep.sim_trials})
    return rep


# --------------------------------------------------------------------------- job handler


def run_collect_job(run) -> dict[str, Any]:
    """Worker handler for ``collect`` jobs (the dashboard's / demo's automatic operator).

    Config: ``{"objects": [names], "pairs_per_object": int, "seed": int,
    "proposals_per_capture": int, "then_retrain": {retrain config} | absent}``. Progress is
    ``stage="collect"`` with ``epoch``/``epochs`` counting saved pairs (so the dashboard's
    progress bar and ETA work unchanged). With ``then_retrain`` a retrain job is queued
    when collection finishes (the demo's collect → train chain).
    """
    from app.worker.enqueue import enqueue_job
    from app.worker.handlers import JobCancelled

    cfg = dict(run.config or {})
    objects = [str(o) for o in cfg.get("objects") or []]
    if not objects:
        raise ValueError("config.objects: name at least one object")
    per_object = int(cfg.get("pairs_per_object", 15))
    total = per_object * len(objects)
    run.progress(stage="collect", epoch=0, epochs=total, force=True)

    def on_progress(info: dict[str, Any]) -> None:
        run.progress(stage="collect", epoch=int(info["done"]), epochs=total,
                     object=info["object"], sim_trials=int(info["sim_trials"]))

    rep = auto_collect(
        run.ctx, objects, pairs_per_object=per_object, seed=int(cfg.get("seed", 0)),
        proposals_per_capture=int(cfg.get("proposals_per_capture", 2)),
        progress=on_progress, should_cancel=run.should_cancel,
    )
    run.progress(stage="collect", epoch=sum(rep.pairs.values()), epochs=total, force=True)
    if rep.cancelled:
        raise JobCancelled("cancelled during collection")
    message = (f"collected {sum(rep.pairs.values())} pairs on {rep.captures} captures "
               f"({rep.sim_trials} simulated lifts)")
    if cfg.get("then_retrain") is not None:
        job = enqueue_job(run.ctx, "retrain", dict(cfg["then_retrain"]), run.operator_id)
        message += f"; queued retrain job {job.id}"
    return {"result_model_id": None, "message": message, "report": rep.to_dict()}


def _register() -> None:
    from app.worker.handlers import register_job_handler

    register_job_handler("collect", run_collect_job)


_register()
