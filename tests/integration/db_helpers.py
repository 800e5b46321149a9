"""Fixtures and builders for the storage/API tests (real SQLite / PostgreSQL, no mocks).

* :func:`make_ctx` — an :class:`AppContext` on a temp data dir (SQLite) or a given URL.
* :func:`small_frame` — a real ``CapturedFrame`` (64×48 synthetic depth + colour), fast.
* :func:`grasp_rows` — deterministic graspnetAPI rows (random rotations, camera frame).
* :func:`capture_with_proposals` — capture + stored proposals without running a proposer.
* :func:`storage_counts` — every table's row count plus the blob count (before/after checks).
* :func:`png16` / :func:`png8` — encode test images with OpenCV.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from app import services
from app.auth import create_operator
from app.config import load_settings
from app.context import AppContext, build_context
from collector.geometry import Pose, quat_from_axis_angle
from db.queries import row_counts

W, H = 64, 48
INTR = {"fx": 60.0, "fy": 60.0, "ppx": 31.5, "ppy": 23.5, "width": W, "height": H,
        "model": "brown_conrady", "coeffs": [0.0] * 5}


def make_ctx(data_dir: Path, db_url: str | None = None, **overrides) -> AppContext:
    settings = load_settings(data_dir=data_dir, database_url=db_url, **overrides)
    return build_context(settings)


def add_operator(ctx: AppContext, name: str, role: str = "operator"):
    with ctx.transaction() as s:
        return create_operator(s, name, role)


def depth_image(seed: int = 0, w: int = W, h: int = H) -> np.ndarray:
    rng = np.random.default_rng(seed)
    depth = np.full((h, w), 700, np.uint16)
    depth[h // 4: 3 * h // 4, w // 4: 3 * w // 4] = 600 + rng.integers(0, 20, (h // 2, w // 2))
    depth[0, 0] = 0  # one invalid pixel
    return depth


def color_image(seed: int = 0, w: int = W, h: int = H) -> np.ndarray:
    rng = np.random.default_rng(seed + 1000)
    return rng.integers(0, 256, (h, w, 3), dtype=np.uint8)


def small_frame(seed: int = 0, color: bool = True):
    from collector.camera import CapturedFrame, Intrinsics

    return CapturedFrame(
        depth=depth_image(seed), color=color_image(seed) if color else None,
        intrinsics=Intrinsics.from_dict(INTR), depth_scale=0.001,
        T_base_camera=Pose(quat_from_axis_angle([1, 0, 0], np.pi), [0.0, 0.0, 0.7]),
        source="replay")


def grasp_rows(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        q = rng.normal(size=4)
        pose = Pose(q / np.linalg.norm(q), rng.uniform(-0.1, 0.1, 3) + [0, 0, 0.6])
        rows.append(pose.to_grasp_row(score=1.0 - 0.01 * i, width=0.05, height=0.02, depth=0.02))
    return np.asarray(rows)


def capture_with_proposals(ctx: AppContext, operator, n: int = 5, seed: int = 0,
                           object_name: str = "005_tomato_soup_can"):
    cap = services.create_capture(ctx, operator, object_name=object_name,
                                  frame=small_frame(seed))
    props = services.store_proposals(ctx, cap.id, grasp_rows(n, seed), proposer="test")
    return cap, props


def storage_counts(ctx: AppContext) -> dict[str, int]:
    with ctx.session() as s:
        counts = row_counts(s)
    counts["blobs"] = ctx.blobs.count()
    return counts


def png16(depth: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", depth)
    assert ok
    return buf.tobytes()


def png8(img_rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", cv2.cvtColor(img_rgb, cv2.COLOR_RGB2BGR) if img_rgb.ndim == 3
                           else img_rgb)
    assert ok
    return buf.tobytes()


@pytest.fixture(name="ctx",
                params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def ctx_fixture(request, tmp_path):
    """An AppContext on SQLite and, in a second run, on a fresh PostgreSQL database."""
    url = None
    if request.param == "postgresql":
        url = request.getfixturevalue("pg_url")
    c = make_ctx(tmp_path / "data", url)
    yield c
    c.close()


@pytest.fixture(name="sqlite_ctx")
def sqlite_ctx_fixture(tmp_path):
    c = make_ctx(tmp_path / "data")
    yield c
    c.close()


class Api:
    """A TestClient on a real app + context, with an admin and an operator token."""

    def __init__(self, ctx: AppContext) -> None:
        from fastapi.testclient import TestClient

        from app.web import create_app

        self.ctx = ctx
        self.app = create_app(ctx.settings, context=ctx)
        self.client = TestClient(self.app)
        self.admin, self.admin_token = add_operator(ctx, "admin", "admin")
        self.operator, self.operator_token = add_operator(ctx, "alice", "operator")

    def headers(self, admin: bool = False) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.admin_token if admin else self.operator_token}"}

    def get(self, url, admin=False, headers=None, **kw):
        return self.client.get(url, headers={**self.headers(admin), **(headers or {})}, **kw)

    def post(self, url, admin=False, headers=None, **kw):
        return self.client.post(url, headers={**self.headers(admin), **(headers or {})}, **kw)

    def delete(self, url, admin=False, headers=None, **kw):
        return self.client.delete(url, headers={**self.headers(admin), **(headers or {})}, **kw)

    def patch(self, url, admin=False, headers=None, **kw):
        return self.client.patch(url, headers={**self.headers(admin), **(headers or {})}, **kw)


@pytest.fixture(name="api")
def api_fixture(tmp_path):
    ctx = make_ctx(tmp_path / "data")
    api = Api(ctx)
    with api.client:
        yield api
    ctx.close()
