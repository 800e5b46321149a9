"""Capture benchmark: one 640×480 synthetic frame → cropped, voxel-downsampled cloud with
camera-facing normals (``collector.scene.frame_to_cloud``), budget ≤ 60 ms (DESIGN §7).

Prints median and p95 of

* ``frame_to_cloud`` (default lims, 3 mm voxels, image-space normals with PCA at depth
  steps) — the budgeted path;
* the same with PCA normals (``normals="pca"``);
* the reference, measured in the same run on the same frames: the standard open3d
  pipeline ``create_from_depth_image`` → ``crop`` (same lims) → ``voxel_down_sample`` →
  ``estimate_normals`` (hybrid radius 9 mm, 20 neighbours) →
  ``orient_normals_towards_camera_location``;
* table removal + clustering (``remove_table`` / ``segment_objects``), not in the budget;
* rendering (``render_scene``), reported separately and excluded from the budget;

and the ratio reference / ours (> 1: ours is faster). Wall times suffer from other load on
a shared machine, so the process CPU time (all threads) is printed too. Usage::

    .venv/bin/python benchmarks/capture.py [--frames 4] [--repeats 15]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np


def _stats(ts: list[float]) -> tuple[float, float]:
    a = np.asarray(ts) * 1e3
    return float(np.median(a)), float(np.percentile(a, 95))


def _open3d_reference(frame, lims, voxel):
    import open3d as o3d

    intr = frame.intrinsics
    pin = o3d.camera.PinholeCameraIntrinsic(intr.width, intr.height, intr.fx, intr.fy,
                                            intr.ppx, intr.ppy)
    img = o3d.geometry.Image(frame.depth)
    pc = o3d.geometry.PointCloud.create_from_depth_image(
        img, pin, depth_scale=1.0 / frame.depth_scale, depth_trunc=lims[5])
    box = o3d.geometry.AxisAlignedBoundingBox(np.array(lims[::2]), np.array(lims[1::2]))
    pc = pc.crop(box).voxel_down_sample(voxel)
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=3 * voxel, max_nn=20))
    pc.orient_normals_towards_camera_location(np.zeros(3))
    return pc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()

    from collector.camera import make_scene, render_scene
    from collector.scene import (
        DEFAULT_LIMS,
        DEFAULT_VOXEL,
        frame_to_cloud,
        remove_table,
        segment_objects,
    )

    scenes = [
        ["005_tomato_soup_can"],
        ["003_cracker_box", "sphere_r35"],
        ["box_60x40x120", "cylinder_r30_h120", "013_apple"],
        ["025_mug"],
    ]
    render_scene(make_scene(scenes[0], 0))  # warm up imports and mesh caches
    render_t, frames = [], []
    for i in range(args.frames):
        spec = make_scene(scenes[i % len(scenes)], 100 + i)
        t = time.perf_counter()
        frames.append(render_scene(spec))
        render_t.append(time.perf_counter() - t)

    cpu: dict[int, list[float]] = {}

    def bench(fn) -> list[float]:
        """Wall times; CPU times (all threads of this process) go to cpu[id(fn)]."""
        fn(frames[0])  # warm-up
        ts = []
        for _ in range(args.repeats):
            for f in frames:
                c = time.process_time()
                t = time.perf_counter()
                fn(f)
                ts.append(time.perf_counter() - t)
                cpu.setdefault(id(fn), []).append(time.process_time() - c)
        return ts

    # interleave ours and the reference so machine load hits both alike
    def ours_fn(f):
        return frame_to_cloud(f)

    def ref_fn(f):
        return _open3d_reference(f, DEFAULT_LIMS, DEFAULT_VOXEL)

    ours, ref = [], []
    for _ in range(3):
        ours += bench(ours_fn)
        ref += bench(ref_fn)
    pca = bench(lambda f: frame_to_cloud(f, normals="pca"))
    clouds = [frame_to_cloud(f) for f in frames]
    seg = []
    for c in clouds * 3:
        t = time.perf_counter()
        segment_objects(remove_table(c).objects, table_removed=True)
        seg.append(time.perf_counter() - t)

    n_pts = statistics.median(len(c) for c in clouds)
    n_ref = statistics.median(len(_open3d_reference(f, DEFAULT_LIMS, DEFAULT_VOXEL).points)
                              for f in frames)
    om, op = _stats(ours)
    rm, rp = _stats(ref)
    print(f"capture benchmark — 640x480 frames: {len(frames)}, samples per path: {len(ours)}, "
          f"CPUs: {os.cpu_count()}, load avg {os.getloadavg()[0]:.2f}")
    print(f"  frame_to_cloud (crop + {DEFAULT_VOXEL * 1e3:.0f} mm voxels + image normals): "
          f"median {om:6.1f} ms  p95 {op:6.1f} ms  ({n_pts:.0f} points)   budget 60 ms")
    pm, pp = _stats(pca)
    print(f"  frame_to_cloud, PCA normals:                       median {pm:6.1f} ms  "
          f"p95 {pp:6.1f} ms")
    print(f"  reference open3d create_from_depth_image pipeline: median {rm:6.1f} ms  "
          f"p95 {rp:6.1f} ms  ({n_ref:.0f} points)")
    print(f"  ratio reference / ours: median {rm / om:.2f}x  p95 {rp / op:.2f}x")
    ocm, ocp = _stats(cpu[id(ours_fn)])
    rcm, rcp = _stats(cpu[id(ref_fn)])
    print(f"  CPU time (less sensitive to other load): ours median {ocm:.1f} ms p95 {ocp:.1f} ms;"
          f" reference median {rcm:.1f} ms p95 {rcp:.1f} ms; ratio {rcm / ocm:.2f}x")
    sm, sp = _stats(seg)
    print(f"  remove_table + segment_objects (not budgeted):     median {sm:6.1f} ms  "
          f"p95 {sp:6.1f} ms")
    gm, gp = _stats(render_t)
    print(f"  render_scene (excluded from the budget):           median {gm:6.1f} ms  "
          f"p95 {gp:6.1f} ms")


if __name__ == "__main__":
    main()
