"""Dataset export / import speed on a seeded database of 640×480 captures.

Workload: ``--captures`` synthetic captures (smooth depth + sensor-like noise, colour),
``--pairs`` pairs per capture, trials on half of them. Times ``export_dataset`` for hf,
npz and csv and ``import_dataset`` of the hf export into an empty database, ``--repeat``
times each; prints median and p95 per operation and its ratio to a reference measured in
the same run: reading every capture's depth + colour blob once (the I/O every image
export must do) — ratio = how much the export costs beyond reading its images.

    .venv/bin/python benchmarks/dataset_io.py [--captures 40] [--pairs 5] [--repeat 3]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.dataset_io import export_dataset, import_dataset  # noqa: E402
from tests.integration.dataset_io_helpers import Frame, intrinsics, make_ctx, rand_pose  # noqa: E402


def seed(ctx, n_captures: int, n_pairs: int, rng: np.random.Generator) -> None:
    from app.auth import create_operator
    from app.services.captures import create_capture
    from db.models import GraspPair, Proposal, Trial

    with ctx.transaction() as s:
        op, _ = create_operator(s, "bench", "admin")
    w, h = 640, 480
    yy, xx = np.mgrid[0:h, 0:w]
    caps = []
    for i in range(n_captures):
        depth = (500 + 0.2 * xx + 0.1 * yy + rng.normal(0, 2, (h, w))).astype(np.uint16)
        depth[150:330, 250:390] -= 80  # an object on the table
        color = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        T = rand_pose(rng, (0, 0, 0.6))
        spec = {"objects": [{"name": "005_tomato_soup_can", "pose": rand_pose(rng)}],
                "T_base_camera": T, "seed": i, "noise": True, "table_size": [1, 1],
                "extra": {}}
        caps.append(create_capture(ctx, op, frame=Frame(depth, color, intrinsics(w, h), 0.001,
                                                        T, spec)))
    with ctx.transaction() as s:
        for cap in caps:
            for j in range(n_pairs):
                p = Proposal(capture_id=cap.id, rank=j, score=0.5, width=0.08, height=0.02,
                             depth=0.02, pose=rand_pose(rng))
                s.add(p)
                s.flush()
                pair = GraspPair(uid=f"{cap.id:08d}-0000-4000-8000-{j:012d}", capture_id=cap.id,
                                 proposal_id=p.id, rigid_pose=list(p.pose),
                                 soft_pose=rand_pose(rng), operator_id=op.id)
                s.add(pair)
                s.flush()
                if j % 2 == 0:
                    s.add(Trial(capture_id=cap.id, pair_id=pair.id, pose=list(pair.soft_pose),
                                outcome="success", operator_id=op.id))


def timed(fn, repeat: int) -> list[float]:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def p95(xs: list[float]) -> float:
    return float(np.percentile(xs, 95))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--captures", type=int, default=40)
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    root = Path(tempfile.mkdtemp(prefix="softgrasp-bench-dsio-"))
    try:
        ctx = make_ctx(root / "src")
        seed(ctx, args.captures, args.pairs, np.random.default_rng(0))
        n = args.captures * args.pairs
        from sqlmodel import select

        from db.models import Capture

        with ctx.session() as s:
            caps = list(s.exec(select(Capture)).all())

        def read_blobs() -> None:
            for c in caps:
                ctx.blobs.get(c.depth_blob)
                ctx.blobs.get(c.color_blob)

        k = iter(range(10**6))
        results = {"reference: read blobs": timed(read_blobs, args.repeat)}
        for fmt, ext in (("hf", ""), ("npz", ".npz"), ("csv", ".csv")):
            results[f"export {fmt}"] = timed(
                lambda fmt=fmt, ext=ext: export_dataset(
                    ctx.engine, ctx.blobs, fmt, root / f"out-{fmt}-{next(k)}{ext}"),
                args.repeat)
        hf = root / "hf-for-import"
        export_dataset(ctx.engine, ctx.blobs, "hf", hf)

        def do_import() -> None:
            dst = make_ctx(root / f"dst-{next(k)}")
            import_dataset(dst.engine, dst.blobs, hf)
            dst.close()

        results["import hf (empty db)"] = timed(do_import, args.repeat)
        ref = statistics.median(results["reference: read blobs"])
        size = sum(p.stat().st_size for p in hf.rglob("*") if p.is_file())
        print(f"{n} pairs on {args.captures} captures of 640x480; hf export {size / 1e6:.1f} MB")
        print(f"{'operation':28s} {'median s':>9s} {'p95 s':>8s} {'pairs/s':>9s} {'ratio':>7s}")
        for name, xs in results.items():
            med = statistics.median(xs)
            print(f"{name:28s} {med:9.3f} {p95(xs):8.3f} {n / med:9.0f} {med / ref:7.1f}")
        ctx.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
