"""PNG16 / colour codecs, upload checks and the point-cloud wire format."""

from __future__ import annotations

import struct

import cv2
import numpy as np
import pytest

from app.services.errors import InvalidInput
from app.services.images import (
    CLOUD_DTYPE,
    cloud_from_bytes,
    cloud_to_bytes,
    decode_color_png,
    decode_depth_png,
    depth_to_cloud,
    encode_color_png,
    encode_depth_png,
)


def test_depth_png_is_lossless_16_bit():
    depth = np.random.default_rng(0).integers(0, 65535, (30, 40), dtype=np.uint16)
    data = encode_depth_png(depth)
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_array_equal(decode_depth_png(data), depth)
    # a standard reader sees the same 16-bit image
    np.testing.assert_array_equal(cv2.imdecode(np.frombuffer(data, np.uint8),
                                               cv2.IMREAD_UNCHANGED), depth)


def test_color_png_keeps_rgb_order():
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 255  # pure red
    data = encode_color_png(rgb)
    bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    assert bgr[0, 0].tolist() == [0, 0, 255]  # a normal viewer shows red
    np.testing.assert_array_equal(decode_color_png(data), rgb)


@pytest.mark.parametrize("make,msg", [
    (lambda: cv2.imencode(".png", np.zeros((4, 4), np.uint8))[1].tobytes(), "16-bit"),
    (lambda: cv2.imencode(".png", np.zeros((4, 4, 3), np.uint16))[1].tobytes(), "single"),
    (lambda: cv2.imencode(".jpg", np.zeros((4, 4), np.uint8))[1].tobytes(), "not a PNG"),
    (lambda: b"\x89PNG\r\n\x1a\n" + b"\0" * 40, "IHDR"),
])
def test_bad_depth_uploads(make, msg):
    with pytest.raises(InvalidInput, match=msg) as exc:
        decode_depth_png(make())
    assert exc.value.field == "depth"


def test_decompression_bomb_refused_before_decoding():
    data = bytearray(cv2.imencode(".png", np.zeros((4, 4), np.uint16))[1].tobytes())
    data[16:24] = struct.pack(">II", 100000, 100000)
    with pytest.raises(InvalidInput, match="each side") as exc:
        decode_depth_png(bytes(data))
    assert exc.value.field == "depth"


def test_cloud_format_and_deprojection():
    depth = np.zeros((3, 4), np.uint16)
    depth[1, 2] = 500  # pixel u=2, v=1 at 0.5 m
    depth[2, 3] = 1000
    color = np.zeros((3, 4, 3), np.uint8)
    color[1, 2] = [10, 20, 30]
    intr = {"fx": 100.0, "fy": 200.0, "ppx": 1.0, "ppy": 1.0}
    cloud = depth_to_cloud(depth, intr, 0.001, color)
    data = cloud_to_bytes(cloud)
    assert CLOUD_DTYPE.itemsize == 15 and len(data) == 2 * 15
    xyz, rgb = cloud_from_bytes(data)
    np.testing.assert_allclose(xyz[0], [(2 - 1) * 0.5 / 100, 0.0, 0.5], atol=1e-7)
    np.testing.assert_allclose(xyz[1], [(3 - 1) * 1.0 / 100, (2 - 1) * 1.0 / 200, 1.0], atol=1e-7)
    assert rgb[0].tolist() == [10, 20, 30]
    # little-endian float32 then 3 bytes
    assert struct.unpack("<fff", data[:12]) == pytest.approx(tuple(xyz[0]))
    assert len(depth_to_cloud(depth, intr, 0.001, None, max_depth=0.6)) == 1
