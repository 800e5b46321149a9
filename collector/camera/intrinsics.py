"""Pinhole intrinsics with RealSense distortion models, and the D415-like default.

Pixel convention (librealsense ``rs2_deproject_pixel_to_point``): the centre of pixel
column u / row v is at image coordinates (u, v); a pixel with depth z (metres) maps to

    x = z · (u − ppx) / fx,   y = z · (v − ppy) / fy,   (camera frame, OpenCV: x right,
                                                          y down, z forward)

after undistortion for ``brown_conrady`` / ``inverse_brown_conrady`` coefficients
``[k1, k2, p1, p2, k3]``. RealSense D4xx depth streams report all-zero coefficients.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

MODELS: tuple[str, ...] = (
    "none",
    "modified_brown_conrady",
    "inverse_brown_conrady",
    "ftheta",
    "brown_conrady",
    "kannala_brandt4",
)

D415_WIDTH, D415_HEIGHT = 640, 480
D415_FX = D415_FY = 615.0
D415_PPX, D415_PPY = 320.3, 238.8
D415_DEPTH_SCALE = 0.001  # metres per depth unit


class IntrinsicsError(ValueError):
    """Invalid intrinsics; ``field`` names the bad entry."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True)
class Intrinsics:
    """Camera intrinsics as ``pyrealsense2.intrinsics`` carries them (model as a string)."""

    fx: float
    fy: float
    ppx: float
    ppy: float
    width: int
    height: int
    model: str = "brown_conrady"
    coeffs: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "ppx", "ppy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise IntrinsicsError(f"must be a finite number, got {v!r}", name)
            object.__setattr__(self, name, float(v))
        for name in ("fx", "fy"):
            if getattr(self, name) <= 0:
                raise IntrinsicsError("must be > 0", name)
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 0 < v <= 16384:
                raise IntrinsicsError(f"must be an integer in 1..16384, got {v!r}", name)
            object.__setattr__(self, name, int(v))
        if self.model not in MODELS:
            raise IntrinsicsError(f"must be one of {', '.join(MODELS)}; got {self.model!r}", "model")
        try:
            coeffs = tuple(float(c) for c in self.coeffs)
        except (TypeError, ValueError):
            raise IntrinsicsError(f"must be 5 numbers, got {self.coeffs!r}", "coeffs") from None
        if len(coeffs) != 5 or not all(math.isfinite(c) for c in coeffs):
            raise IntrinsicsError(f"must be 5 finite numbers, got {self.coeffs!r}", "coeffs")
        object.__setattr__(self, "coeffs", coeffs)

    # ---- conversions
    @property
    def K(self) -> np.ndarray:
        """3×3 camera matrix [[fx, 0, ppx], [0, fy, ppy], [0, 0, 1]]."""
        return np.array([[self.fx, 0.0, self.ppx], [0.0, self.fy, self.ppy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) — the numpy shape of an image."""
        return (self.height, self.width)

    def to_dict(self) -> dict[str, Any]:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "ppx": self.ppx,
            "ppy": self.ppy,
            "model": self.model,
            "coeffs": list(self.coeffs),
        }

    @classmethod
    def from_dict(cls, d: Any) -> Intrinsics:
        """Inverse of :meth:`to_dict`; missing or bad entries raise :class:`IntrinsicsError`."""
        if not isinstance(d, dict):
            raise IntrinsicsError(f"expected a JSON object, got {type(d).__name__}", "intrinsics")
        for key in ("width", "height", "fx", "fy", "ppx", "ppy"):
            if key not in d:
                raise IntrinsicsError("missing", key)
        return cls(
            fx=d["fx"],
            fy=d["fy"],
            ppx=d["ppx"],
            ppy=d["ppy"],
            width=d["width"],
            height=d["height"],
            model=d.get("model", "brown_conrady"),
            coeffs=tuple(d.get("coeffs", (0.0,) * 5)),
        )

    @classmethod
    def from_rs(cls, intr: Any) -> Intrinsics:
        """From a ``pyrealsense2.intrinsics`` (real or :mod:`collector.camera.rs`)."""
        model = getattr(intr.model, "name", None) or str(intr.model).split(".")[-1]
        return cls(intr.fx, intr.fy, intr.ppx, intr.ppy, int(intr.width), int(intr.height),
                   model, tuple(intr.coeffs))

    def scaled(self, width: int, height: int) -> Intrinsics:
        """The same lens at another resolution (fx, ppx scale with width; fy, ppy with height)."""
        sx, sy = width / self.width, height / self.height
        return Intrinsics(self.fx * sx, self.fy * sy, (self.ppx + 0.5) * sx - 0.5,
                          (self.ppy + 0.5) * sy - 0.5, width, height, self.model, self.coeffs)

    # ---- rays
    def pixel_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """(X, Y) float32 arrays (H, W): the camera-frame point at depth 1 of every pixel.

        Deprojection is then ``(X·z, Y·z, z)``. Cached per intrinsics (read-only arrays).
        """
        return _pixel_rays(self)


def d415_intrinsics() -> Intrinsics:
    """The synthetic camera: D415-like depth stream, 640×480, fx = fy = 615, no distortion."""
    return Intrinsics(D415_FX, D415_FY, D415_PPX, D415_PPY, D415_WIDTH, D415_HEIGHT)


@functools.lru_cache(maxsize=16)
def _pixel_rays(intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    u = np.arange(intr.width, dtype=np.float64)
    v = np.arange(intr.height, dtype=np.float64)
    uu, vv = np.meshgrid(u, v)
    x = (uu - intr.ppx) / intr.fx
    y = (vv - intr.ppy) / intr.fy
    k1, k2, p1, p2, k3 = intr.coeffs
    if any(intr.coeffs) and intr.model == "inverse_brown_conrady":
        # librealsense: closed-form correction of the normalised coordinates
        r2 = x * x + y * y
        f = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2
        ux = x * f + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        uy = y * f + 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
        x, y = ux, uy
    elif any(intr.coeffs) and intr.model == "brown_conrady":
        # librealsense: 10 fixed-point iterations to undo forward distortion
        x0, y0 = x.copy(), y.copy()
        for _ in range(10):
            r2 = x * x + y * y
            icdist = 1.0 / (1 + ((k3 * r2 + k2) * r2 + k1) * r2)
            dx = 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
            dy = 2 * p2 * x * y + p1 * (r2 + 2 * y * y)
            x = (x0 - dx) * icdist
            y = (y0 - dy) * icdist
    xs = x.astype(np.float32)
    ys = y.astype(np.float32)
    xs.setflags(write=False)
    ys.setflags(write=False)
    return xs, ys
