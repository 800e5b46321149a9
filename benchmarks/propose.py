"""Benchmark: built-in proposer, 20 ranked grasps for one 640×480 synthetic scene.

Times :func:`collector.grasping.propose_for_frame` end to end (depth frame → cropped,
voxelised cloud → table removal, shadows, hand search, collision check → NMS → top 20),
on pre-rendered scenes (rendering is the camera's cost, not the proposer's). Prints the
median and p95 over ``--repeats`` runs per scene, and the ratio against the reference
implementation measured in the same run: the same detector with its hand search done one
candidate at a time (``vectorized=False``; identical grasps). Budget (DESIGN §7): ≤ 1 s.

    .venv/bin/python benchmarks/propose.py [--repeats 7] [--ref-repeats 2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from collector.camera import make_scene, render_scene
from collector.grasping import AntipodalDetector, propose_for_frame

SCENES = [("005_tomato_soup_can", 1), ("003_cracker_box", 1), ("017_orange", 1)]


class _LoopDetector(AntipodalDetector):
    """The reference: the per-candidate loop."""

    def get_grasp(self, *args, **kw):
        kw["vectorized"] = False
        return super().get_grasp(*args, **kw)


def _time(fn, repeats: int) -> tuple[np.ndarray, np.ndarray]:
    """Wall-clock and process-CPU seconds per call (CPU time shows the cost on a shared box)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return np.asarray(wall), np.asarray(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--ref-repeats", type=int, default=2)
    args = ap.parse_args()
    frames = [(name, render_scene(make_scene([name], seed=seed))) for name, seed in SCENES]
    fast, slow = AntipodalDetector(), _LoopDetector()
    all_fast, all_slow, all_cpu = [], [], []
    print(f"{'scene':24s} {'n':>3} {'median ms':>10} {'p95 ms':>8} {'cpu ms':>7} "
          f"{'ref median ms':>14} {'ratio':>6}")
    for name, frame in frames:
        propose_for_frame(frame, fast, top=20)  # warm-up (imports, caches)
        gg = propose_for_frame(frame, fast, top=20)
        t_fast, c_fast = _time(lambda f=frame: propose_for_frame(f, fast, top=20), args.repeats)
        t_slow, _ = _time(lambda f=frame: propose_for_frame(f, slow, top=20), args.ref_repeats)
        all_fast.append(t_fast)
        all_slow.append(t_slow)
        all_cpu.append(c_fast)
        print(f"{name:24s} {len(gg):3d} {np.median(t_fast) * 1e3:10.0f} "
              f"{np.percentile(t_fast, 95) * 1e3:8.0f} {np.median(c_fast) * 1e3:7.0f} "
              f"{np.median(t_slow) * 1e3:14.0f} {np.median(t_slow) / np.median(t_fast):6.1f}x")
    f, s = np.concatenate(all_fast), np.concatenate(all_slow)
    c = np.concatenate(all_cpu)
    print(f"{'all scenes':24s} {'':3s} {np.median(f) * 1e3:10.0f} {np.percentile(f, 95) * 1e3:8.0f} "
          f"{np.median(c) * 1e3:7.0f} {np.median(s) * 1e3:14.0f} {np.median(s) / np.median(f):6.1f}x")
    print(f"budget 1000 ms: {'OK' if np.percentile(f, 95) <= 1.0 else 'OVER'} (p95)")


if __name__ == "__main__":
    main()
