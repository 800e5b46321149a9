"""Dataset snapshot for a retrain: the live pairs and their depth images, read from the DB.

The snapshot is every pair with ``deleted_at IS NULL`` and ``id ≤`` the largest pair id at
the moment of the snapshot (pairs saved while the job runs belong to the next one), with
the depth image of each capture decoded from its PNG blob. Images of a size other than the
most common one are resized (nearest neighbour, so 0 stays invalid) to it. The dataset
fingerprint is :meth:`model.PairsDataset.fingerprint` (sha256 over poses, indices, images,
scales and labels).
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np
from sqlalchemy import func, select

from db.models import Capture, GraspPair, ObjectInfo

GP, CAP, OBJ = GraspPair.__table__, Capture.__table__, ObjectInfo.__table__


@dataclass
class Snapshot:
    dataset: Any  # model.PairsDataset
    max_pair_id: int
    capture_ids: list[int]
    resized: int  # images resized to the common shape

    @property
    def fingerprint(self) -> str:
        return self.dataset.fingerprint()


def _decode(ctx, sha: str) -> np.ndarray:
    from app.services.images import decode_depth_png

    return decode_depth_png(ctx.blobs.get(sha), "depth")


def _fit(depth: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    if depth.shape == shape:
        return depth
    import cv2

    return cv2.resize(depth, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def load_images(ctx, capture_rows: list[tuple]) -> tuple[np.ndarray, np.ndarray, int]:
    """(depth (M, H, W) uint16, depth_scale (M,), number resized) for (id, blob, scale, w, h) rows."""
    shapes = Counter((int(h), int(w)) for _, _, _, w, h in capture_rows)
    shape = shapes.most_common(1)[0][0]
    depth = np.empty((len(capture_rows), *shape), np.uint16)
    resized = 0
    for i, (_cid, sha, _scale, _w, _h) in enumerate(capture_rows):
        d = _decode(ctx, sha)
        if d.shape != shape:
            resized += 1
        depth[i] = _fit(d, shape)
    scales = np.array([float(r[2]) for r in capture_rows], np.float64)
    return depth, scales, resized


def snapshot_pairs(ctx, max_pair_id: int | None = None) -> Snapshot:
    """The live pairs (``id ≤ max_pair_id``) as a :class:`model.PairsDataset`."""
    from model import PairsDataset

    with ctx.engine.connect() as conn:
        if max_pair_id is None:
            max_pair_id = int(conn.execute(select(func.max(GP.c.id))).scalar() or 0)
        rows = conn.execute(
            select(GP.c.id, GP.c.capture_id, GP.c.rigid_pose, GP.c.soft_pose,
                   func.coalesce(OBJ.c.name, "(unknown)"), func.coalesce(OBJ.c.category, "other"))
            .select_from(GP.join(CAP, GP.c.capture_id == CAP.c.id)
                         .outerjoin(OBJ, CAP.c.object_id == OBJ.c.id))
            .where(GP.c.deleted_at.is_(None), GP.c.id <= max_pair_id)
            .order_by(GP.c.id)
        ).all()
        cap_ids = sorted({int(r[1]) for r in rows})
        caps = conn.execute(
            select(CAP.c.id, CAP.c.depth_blob, CAP.c.depth_scale, CAP.c.width, CAP.c.height,
                   CAP.c.intrinsics).where(CAP.c.id.in_(cap_ids)).order_by(CAP.c.id)
        ).all() if cap_ids else []
    if not rows:
        from model import TrainingDataError

        raise TrainingDataError("pairs: the database holds no live pairs to train on")
    depth, scales, resized = load_images(ctx, [tuple(c[:5]) for c in caps])
    index = {int(c[0]): i for i, c in enumerate(caps)}

    def pose(v):
        return json.loads(v) if isinstance(v, str) else v

    ds = PairsDataset(
        rigid=np.array([pose(r[2]) for r in rows], np.float64),
        soft=np.array([pose(r[3]) for r in rows], np.float64),
        capture_index=np.array([index[int(r[1])] for r in rows], np.int64),
        depth=depth,
        depth_scale=scales,
        object=np.array([r[4] for r in rows]),
        category=np.array([r[5] for r in rows]),
        pair_id=np.array([int(r[0]) for r in rows], np.int64),
        capture_id=np.array([int(c[0]) for c in caps], np.int64),
        intrinsics=np.array([json.dumps(c[5] if not isinstance(c[5], str) else json.loads(c[5]))
                             for c in caps]),
    )
    return Snapshot(ds, int(max_pair_id), [int(c[0]) for c in caps], resized)


def all_capture_images(ctx, limit: int | None = None) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Every capture's depth (for the autoencoder): (depth, scales, max capture id, resized)."""
    with ctx.engine.connect() as conn:
        q = select(CAP.c.id, CAP.c.depth_blob, CAP.c.depth_scale, CAP.c.width,
                   CAP.c.height).order_by(CAP.c.id.desc())
        if limit:
            q = q.limit(limit)
        caps = [tuple(r) for r in conn.execute(q).all()][::-1]
    depth, scales, resized = load_images(ctx, caps)
    return depth, scales, int(caps[-1][0]) if caps else 0, resized


def capture_counts(ctx, since_id: int) -> tuple[int, int]:
    """(all captures, captures with id > since_id)."""
    with ctx.engine.connect() as conn:
        total = int(conn.execute(select(func.count()).select_from(CAP)).scalar() or 0)
        new = int(conn.execute(select(func.count()).select_from(CAP)
                               .where(CAP.c.id > since_id)).scalar() or 0)
    return total, new
