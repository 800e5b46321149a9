"""Many lift trials in a process pool (MuJoCo releases no GIL worth sharing; processes scale).

``run_trials(jobs, workers=2)`` keeps the input order. A :class:`TrialJob` is plain data
(scene spec as a dict, pose as 7 floats) so it pickles cheaply; object meshes and convex
pieces are cached per worker process (and on disk, see :mod:`collector.robot.mjcf`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from collector.geometry import Pose
from collector.robot.lift import LiftResult, simulate_lift
from collector.robot.params import TIP_DEPTH
from collector.scenespec import SceneSpec


@dataclass(frozen=True)
class TrialJob:
    spec: dict  # SceneSpec.to_dict()
    pose7: tuple[float, ...]  # grasp pose in the spec's camera frame, [qw,qx,qy,qz,tx,ty,tz]
    gripper: str = "finray"
    seed: int = 0
    tip_depth: float = TIP_DEPTH

    @classmethod
    def make(cls, spec: SceneSpec, pose: Pose, gripper: str = "finray", seed: int = 0,
             tip_depth: float = TIP_DEPTH) -> TrialJob:
        return cls(spec.to_dict(), tuple(pose.to_list()), gripper, int(seed), float(tip_depth))


_SPECS: dict[str, SceneSpec] = {}


def run_job(job: TrialJob) -> LiftResult:
    """One trial (the function each worker runs)."""
    key = repr(job.spec)
    spec = _SPECS.get(key)
    if spec is None:
        spec = _SPECS[key] = SceneSpec.from_dict(job.spec)
        if len(_SPECS) > 256:
            _SPECS.clear()
    return simulate_lift(spec, Pose.from_array7(job.pose7), job.gripper, job.seed,
                         tip_depth=job.tip_depth)


def default_workers() -> int:
    return max(1, min(len(os.sched_getaffinity(0)), 8))


def run_trials(
    jobs: Sequence[TrialJob],
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[LiftResult]:
    """Run ``jobs`` (order kept). ``workers=1`` runs in this process.
    ``progress(done, total)`` is called after each finished trial."""
    jobs = list(jobs)
    n = len(jobs)
    workers = default_workers() if workers is None else max(1, int(workers))
    if workers == 1 or n <= 1:
        out = []
        for i, j in enumerate(jobs):
            out.append(run_job(j))
            if progress:
                progress(i + 1, n)
        return out
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    chunk = max(1, min(8, n // (workers * 4) or 1))
    out = []
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for i, r in enumerate(pool.map(run_job, jobs, chunksize=chunk)):
            out.append(r)
            if progress:
                progress(i + 1, n)
    return out
