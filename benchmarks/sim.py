"""Simulated lift throughput: trials/s in one process vs a process pool.

Workload: Fin-ray top-down grasps on a cylinder and a soup can at tip depths 1–7 cm
(mixed successes and early-stopped failures, like the auto-collector's search), plus
rigid trials. Prints per-trial wall time (median, p95) in one process and the pool's
trials/s, with the ratio pool / single (the reference measured in the same run).
Target (DESIGN §7): ≥ 10 trials/s over 2 cores.

    .venv/bin/python benchmarks/sim.py [--n 40] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from collector.geometry import Pose, look_at  # noqa: E402
from collector.objects import get_object, resting_pose  # noqa: E402
from collector.robot.parallel import TrialJob, run_job, run_trials  # noqa: E402
from collector.scenespec import PlacedObject, SceneSpec  # noqa: E402

CAM = look_at([0, 0, 0.6], [0, 0, 0], up=(1, 0, 0))
R = np.stack([[0, 0, -1], [0, 1, 0], [1, 0, 0]], axis=1).astype(float)


def workload(n: int) -> list[TrialJob]:
    jobs = []
    names = ["cylinder_r30_h100", "005_tomato_soup_can"]
    for i in range(n):
        name = names[i % 2]
        spec = SceneSpec((PlacedObject(name, resting_pose(name)),), CAM)
        d = 0.01 * (1 + i % 7)
        h = float(get_object(name).extents[2])
        pose = CAM.inverse() @ Pose.from_rt(R, [0, 0, h - d + 0.02])
        jobs.append(TrialJob.make(spec, pose, "rigid" if i % 5 == 4 else "finray", seed=i))
    return jobs


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    jobs = workload(a.n)
    run_job(jobs[0])  # warm caches (meshes, convex pieces)
    times, cpu = [], []
    t0 = time.perf_counter()
    ok = 0
    for j in jobs:
        t, c = time.perf_counter(), time.process_time()
        ok += run_job(j).success
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    single = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run_trials(jobs, workers=a.workers)
    pool = time.perf_counter() - t0
    assert sum(r.success for r in res) == ok, "pool and single process disagree"
    ms = np.array(times) * 1000
    print(f"trials: {a.n} ({ok} successes)")
    print(f"single process: median {np.median(ms):.1f} ms/trial, p95 {np.percentile(ms, 95):.1f} ms, "
          f"{a.n / single:.1f} trials/s")
    cpu_ms = np.array(cpu) * 1000
    print(f"single process CPU time: median {np.median(cpu_ms):.1f} ms/trial, mean "
          f"{cpu_ms.mean():.1f} ms -> CPU-bound bound for {a.workers} free cores: "
          f"{a.workers * 1000 / cpu_ms.mean():.1f} trials/s (wall figures depend on machine load)")
    print(f"pool ({a.workers} workers): {a.n / pool:.1f} trials/s "
          f"(ratio vs single {single / pool:.2f}x; target >= 10 trials/s)")


if __name__ == "__main__":
    main()
