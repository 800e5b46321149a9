"""PNG encoding/decoding of capture images with OpenCV, and the point-cloud wire format.

* Depth: single-channel **16-bit** PNG, raw sensor units (metres = value × depth_scale,
  0 = invalid).
* Colour: 8-bit 3-channel PNG (stored the usual way, so viewers show true colours; in
  memory frames hold RGB, OpenCV's BGR is converted at the boundary).
* Uploads are checked before decoding: PNG signature, and the IHDR size must not exceed
  :data:`MAX_SIDE` pixels a side (no decompression bombs).

Point cloud binary (``application/octet-stream``, :func:`cloud_to_bytes`): ``N`` packed
little-endian records of 15 bytes, ``x, y, z`` as float32 metres in the capture's camera
frame (OpenCV: x right, y down, z forward), then ``r, g, b`` as uint8. ``N`` is the body
length / 15 (also sent as the ``X-Point-Count`` header). Deprojection is pinhole:
``z = d·s, x = (u − ppx)·z/fx, y = (v − ppy)·z/fy`` for every pixel with d > 0 (lens
distortion ignored, as for RealSense depth which is already rectified).
"""

from __future__ import annotations

import struct

import numpy as np

from app.services.errors import InvalidInput

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_SIDE = 4096
CLOUD_DTYPE = np.dtype([("xyz", "<f4", (3,)), ("rgb", "u1", (3,))])
CLOUD_FORMAT = "xyz:float32le*3,rgb:uint8*3 (15 bytes/point, camera frame, metres)"
assert CLOUD_DTYPE.itemsize == 15


def _cv2():
    import cv2

    return cv2


def png_size(data: bytes, field: str) -> tuple[int, int]:
    """(width, height) from the IHDR chunk; :class:`InvalidInput` when not a PNG."""
    if not isinstance(data, bytes | bytearray) or len(data) < 33 or data[:8] != PNG_SIGNATURE:
        raise InvalidInput("not a PNG file (bad signature)", field)
    if data[12:16] != b"IHDR":
        raise InvalidInput("not a PNG file (no IHDR header)", field)
    width, height = struct.unpack(">II", data[16:24])
    if not (0 < width <= MAX_SIDE and 0 < height <= MAX_SIDE):
        raise InvalidInput(f"image is {width}×{height}; each side must be 1–{MAX_SIDE} px", field)
    return width, height


def decode_depth_png(data: bytes, field: str = "depth") -> np.ndarray:
    """A uint16 H×W array from a 16-bit single-channel PNG, else :class:`InvalidInput`."""
    png_size(data, field)
    cv2 = _cv2()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InvalidInput("PNG could not be decoded (corrupt file)", field)
    channels = 1 if img.ndim == 2 else img.shape[2]
    if img.dtype != np.uint16 or channels != 1:
        bits = img.dtype.itemsize * 8
        raise InvalidInput(
            f"depth must be a 16-bit single-channel PNG, got {bits}-bit with {channels} "
            "channel(s)", field)
    return img


def decode_color_png(data: bytes, field: str = "color") -> np.ndarray:
    """A uint8 H×W×3 **RGB** array from an 8-bit colour PNG (alpha dropped)."""
    png_size(data, field)
    cv2 = _cv2()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InvalidInput("PNG could not be decoded (corrupt file)", field)
    if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] not in (3, 4):
        channels = 1 if img.ndim == 2 else img.shape[2]
        raise InvalidInput(
            f"colour must be an 8-bit RGB PNG, got {img.dtype.itemsize * 8}-bit with "
            f"{channels} channel(s)", field)
    code = cv2.COLOR_BGRA2RGB if img.shape[2] == 4 else cv2.COLOR_BGR2RGB
    return cv2.cvtColor(img, code)


def encode_depth_png(depth: np.ndarray) -> bytes:
    if depth.dtype != np.uint16 or depth.ndim != 2:
        raise InvalidInput(f"depth must be uint16 H×W, got {depth.dtype} {depth.shape}", "depth")
    ok, buf = _cv2().imencode(".png", np.ascontiguousarray(depth))
    if not ok:  # pragma: no cover
        raise InvalidInput("depth could not be encoded as PNG", "depth")
    return buf.tobytes()


def encode_color_png(color_rgb: np.ndarray) -> bytes:
    if color_rgb.dtype != np.uint8 or color_rgb.ndim != 3 or color_rgb.shape[2] != 3:
        raise InvalidInput(
            f"colour must be uint8 H×W×3 RGB, got {color_rgb.dtype} {color_rgb.shape}", "color")
    cv2 = _cv2()
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(color_rgb),
                                                cv2.COLOR_RGB2BGR))
    if not ok:  # pragma: no cover
        raise InvalidInput("colour could not be encoded as PNG", "color")
    return buf.tobytes()


def depth_to_cloud(
    depth: np.ndarray,
    intrinsics: dict,
    depth_scale: float,
    color_rgb: np.ndarray | None = None,
    stride: int = 1,
    max_depth: float | None = None,
) -> np.ndarray:
    """Structured array of :data:`CLOUD_DTYPE` for every valid pixel (every ``stride``-th)."""
    d = depth[::stride, ::stride].astype(np.float32) * np.float32(depth_scale)
    v, u = np.nonzero(d > 0)
    z = d[v, u]
    if max_depth is not None:
        keep = z <= max_depth
        v, u, z = v[keep], u[keep], z[keep]
    us = u.astype(np.float32) * stride
    vs = v.astype(np.float32) * stride
    out = np.empty(z.shape[0], dtype=CLOUD_DTYPE)
    out["xyz"][:, 0] = (us - np.float32(intrinsics["ppx"])) * z / np.float32(intrinsics["fx"])
    out["xyz"][:, 1] = (vs - np.float32(intrinsics["ppy"])) * z / np.float32(intrinsics["fy"])
    out["xyz"][:, 2] = z
    if color_rgb is not None:
        out["rgb"] = color_rgb[::stride, ::stride][v, u]
    else:
        out["rgb"] = 180
    return out


def cloud_to_bytes(cloud: np.ndarray) -> bytes:
    return np.ascontiguousarray(cloud, dtype=CLOUD_DTYPE).tobytes()


def cloud_from_bytes(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """(xyz float32 (N,3), rgb uint8 (N,3)) from :func:`cloud_to_bytes` output."""
    if len(data) % CLOUD_DTYPE.itemsize:
        raise ValueError(f"cloud length {len(data)} is not a multiple of 15 bytes")
    arr = np.frombuffer(data, dtype=CLOUD_DTYPE)
    return arr["xyz"].copy(), arr["rgb"].copy()
