"""Captures over HTTP: upload (PNG16 + colour + intrinsics), images, cloud, bad uploads."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from app.services.images import cloud_from_bytes
from tests.integration.db_helpers import (  # noqa: F401
    INTR,
    api_fixture,
    color_image,
    depth_image,
    grasp_rows,
    png8,
    png16,
    storage_counts,
)

V1 = "/api/v1"


def _upload(api, depth=None, color=None, intr=None, **form):
    files = {"depth": ("d.png", png16(depth_image()) if depth is None else depth, "image/png")}
    if color is not None:
        files["color"] = ("c.png", color, "image/png")
    data = {"intrinsics": json.dumps(INTR if intr is None else intr), **form}
    return api.post(V1 + "/captures/upload", files=files, data=data)


def test_upload_roundtrip_images_and_cloud(api):
    depth, color = depth_image(5), color_image(5)
    T = [0, 1, 0, 0, 0.1, 0.2, 0.7]
    r = _upload(api, png16(depth), png8(color), depth_scale="0.001", T_base_camera=json.dumps(T),
                object="005_tomato_soup_can")
    assert r.status_code == 201, r.text
    cap = r.json()
    assert cap["source"] == "upload" and cap["object"] == "005_tomato_soup_can"
    assert cap["category"] == "cylindrical" and cap["has_color"] is True
    assert cap["operator_id"] == api.operator.id and cap["T_base_camera"] == T
    assert cap["width"] == 64 and cap["height"] == 48 and cap["intrinsics"]["fx"] == 60.0
    got = api.get(V1 + f"/captures/{cap['id']}").json()
    assert got["id"] == cap["id"] and got["created_at"] == cap["created_at"]

    d = api.get(V1 + f"/captures/{cap['id']}/depth.png")
    assert d.headers["content-type"] == "image/png"
    back = cv2.imdecode(np.frombuffer(d.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, depth)
    c = api.get(V1 + f"/captures/{cap['id']}/color.png")
    rgb = cv2.cvtColor(cv2.imdecode(np.frombuffer(c.content, np.uint8), cv2.IMREAD_COLOR),
                       cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(rgb, color)

    cl = api.get(V1 + f"/captures/{cap['id']}/cloud")
    assert cl.headers["content-type"] == "application/octet-stream"
    n = int(cl.headers["x-point-count"])
    assert n == int(np.count_nonzero(depth)) and len(cl.content) == 15 * n
    xyz, rgbs = cloud_from_bytes(cl.content)
    v, u = 10, 20  # check one pixel's deprojection
    z = depth[v, u] * 0.001
    idx = int(np.count_nonzero(depth.reshape(-1)[: v * 64 + u]))
    np.testing.assert_allclose(xyz[idx], [(u - 31.5) * z / 60, (v - 23.5) * z / 60, z],
                               rtol=1e-6)
    assert rgbs[idx].tolist() == color[v, u].tolist()
    half = api.get(V1 + f"/captures/{cap['id']}/cloud", params={"stride": 2})
    assert int(half.headers["x-point-count"]) < n / 3
    assert api.get(V1 + "/captures").json()[0]["id"] == cap["id"]
    assert api.get(V1 + "/captures", params={"object": "nothing"}).json() == []


def test_upload_without_colour_and_custom_object(api):
    r = _upload(api, object="my_mug", category="cylindrical")
    assert r.status_code == 201, r.text
    cap = r.json()
    assert cap["has_color"] is False and cap["category"] == "cylindrical"
    assert cap["T_base_camera"] == [1, 0, 0, 0, 0, 0, 0]
    assert api.get(V1 + f"/captures/{cap['id']}/color.png").status_code == 404
    objects = {o["name"]: o for o in api.get(V1 + "/objects").json()}
    assert objects["my_mug"]["in_library"] is False
    assert objects["005_tomato_soup_can"]["category"] == "cylindrical"


BAD = [
    ("8-bit depth", dict(depth=cv2.imencode(".png", np.zeros((48, 64), np.uint8))[1].tobytes()),
     422, "depth", "16-bit"),
    ("depth size", dict(depth=png16(np.zeros((40, 64), np.uint16))), 422, "depth", "intrinsics"),
    ("jpeg depth", dict(depth=cv2.imencode(".jpg", np.zeros((48, 64), np.uint8))[1].tobytes()),
     422, "depth", "PNG"),
    ("colour size", dict(color=png8(np.zeros((10, 10, 3), np.uint8))), 422, "color", "matching"),
    ("16-bit colour", dict(color=png16(np.zeros((48, 64), np.uint16))), 422, "color", "8-bit"),
    ("intrinsics fx", dict(intr={**INTR, "fx": -3}), 422, "intrinsics.fx", "greater"),
    ("intrinsics missing", dict(intr={"fx": 1}), 422, "intrinsics.fy", "required"),
    ("intrinsics json", dict(intr=None, raw_intr="{nope"), 422, "intrinsics", "JSON"),
    ("T_base_camera", dict(T_base_camera=json.dumps([2, 0, 0, 0, 0, 0, 0])), 422,
     "T_base_camera", "norm"),
    ("depth_scale", dict(depth_scale="-1"), 422, "depth_scale", "greater"),
    ("unknown object", dict(object="no_such_object"), 422, "object", "unknown"),
    ("bad category", dict(object="thing", category="blob"), 422, "category", "one of"),
]


@pytest.mark.parametrize("case", BAD, ids=[b[0] for b in BAD])
def test_bad_upload_names_field_and_writes_nothing(api, case):
    _name, kw, status, field, msg = case
    kw = dict(kw)
    before = storage_counts(api.ctx)
    if "raw_intr" in kw:
        files = {"depth": ("d.png", png16(depth_image()), "image/png")}
        r = api.post(V1 + "/captures/upload", files=files, data={"intrinsics": kw["raw_intr"]})
    else:
        r = _upload(api, **kw)
    assert r.status_code == status, r.text
    body = r.json()
    assert body["field"] == field, body
    assert msg.lower() in body["detail"].lower(), body
    assert storage_counts(api.ctx) == before


def test_oversized_upload_is_413_and_writes_nothing(tmp_path):
    from tests.integration.db_helpers import Api, make_ctx

    ctx = make_ctx(tmp_path / "d", max_upload_mb=0.005)  # 5 KiB
    api = Api(ctx)
    before = storage_counts(ctx)
    big = png16(np.random.default_rng(0).integers(0, 65535, (48, 64), dtype=np.uint16))
    assert len(big) > 5 * 1024
    with api.client:
        r = _upload(api, depth=big)
        assert r.status_code == 413 and r.json()["field"] == "body"
        assert "upload limit" in r.json()["detail"]
        # chunked body (no Content-Length) is bounded too
        def gen():
            for _ in range(20):
                yield b"x" * 1024
        r2 = api.client.post(V1 + "/pairs", content=gen(), headers={
            **api.headers(), "Content-Type": "application/json"})
        assert r2.status_code == 413
    assert storage_counts(ctx) == before
    ctx.close()


def test_unknown_capture_ids(api):
    for path in ("/captures/999", "/captures/999/depth.png", "/captures/999/cloud",
                 "/captures/999/proposals"):
        r = api.get(V1 + path)
        assert r.status_code == 404 and r.json()["field"] == "capture_id", path
    assert api.get(V1 + "/captures/0").status_code == 422
    assert api.get(V1 + "/captures/99999999999999999999999").status_code == 422
