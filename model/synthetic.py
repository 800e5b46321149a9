"""Procedural paired data whose correct correction depends on geometry visible in depth.

Used by the proof-it-learns tests and the benchmarks (fast; no meshes, no renderer).

Scene: a top-down camera ``CAMERA_HEIGHT`` above a table; the depth image is an
orthographic height map (pixel pitch ``PIXEL_M``) with 1 mm Gaussian noise and ~1 %
invalid pixels; depth_scale 0.001 m/unit. Camera frame: x right, y down the image, z
towards the table. One object per capture, placed at random (x, y):

* ``cylindrical`` — upright cylinder (flat disc top);  soft = rigid pushed **+3 cm along
  the approach** (deeper).
* ``rectangular`` — box with a random yaw;  soft = rigid with the **tilt removed**
  (approach = camera +z, closing direction projected to the table plane).
* ``spherical`` — sphere;  soft = rigid **re-centred** over the sphere's centre (x, y).

Rigid grasps: centre near the object's top (±15 mm in x, y; 10 mm below the top), the
approach tilted by up to 25° from straight down, random closing direction.
"""

from __future__ import annotations

import numpy as np

from collector.geometry import matrix_to_quat
from model.dataset import PairsDataset

CAMERA_HEIGHT = 0.5
PIXEL_M = 0.003
DEPTH_SCALE = 0.001
CATEGORIES = ("cylindrical", "rectangular", "spherical")


def _object_params(category: str, rng: np.random.Generator) -> dict:
    if category == "cylindrical":
        return {"r": rng.uniform(0.025, 0.04), "h": rng.uniform(0.06, 0.12)}
    if category == "rectangular":
        return {"a": rng.uniform(0.03, 0.045), "b": rng.uniform(0.015, 0.03), "h": rng.uniform(0.03, 0.07)}
    if category == "spherical":
        return {"r": rng.uniform(0.03, 0.05)}
    raise ValueError(f"category: unknown synthetic category {category!r}")


def height_map(category: str, params: dict, cx: float, cy: float, yaw: float, size: int) -> np.ndarray:
    """Object height above the table (m) on a size×size grid centred on the camera axis."""
    c = (np.arange(size) - (size - 1) / 2) * PIXEL_M
    x, y = np.meshgrid(c, c)  # x along columns, y along rows
    dx, dy = x - cx, y - cy
    if category == "cylindrical":
        return np.where(dx**2 + dy**2 <= params["r"] ** 2, params["h"], 0.0)
    if category == "rectangular":
        u = np.cos(yaw) * dx + np.sin(yaw) * dy
        v = -np.sin(yaw) * dx + np.cos(yaw) * dy
        return np.where((np.abs(u) <= params["a"]) & (np.abs(v) <= params["b"]), params["h"], 0.0)
    r = params["r"]
    rho2 = dx**2 + dy**2
    return np.where(rho2 <= r**2, r + np.sqrt(np.clip(r**2 - rho2, 0, None)), 0.0)


def top_height(category: str, params: dict) -> float:
    return params["h"] if category != "spherical" else 2 * params["r"]


def render_depth(hmap: np.ndarray, rng: np.random.Generator, noise_m: float = 0.001, invalid: float = 0.01) -> np.ndarray:
    """Height map → uint16 depth (0 = invalid) at ``DEPTH_SCALE``."""
    d = CAMERA_HEIGHT - hmap + rng.normal(0.0, noise_m, hmap.shape)
    out = np.round(d / DEPTH_SCALE).astype(np.uint16)
    out[rng.random(hmap.shape) < invalid] = 0
    return out


def _frame(approach: np.ndarray, closing_hint: np.ndarray) -> np.ndarray:
    a = approach / np.linalg.norm(approach)
    b = closing_hint - a * (closing_hint @ a)
    b /= np.linalg.norm(b)
    return np.stack([a, b, np.cross(a, b)], axis=1)


def rigid_grasp(top_xy: np.ndarray, top_z: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a shallow, tilted, off-centre rigid grasp over an object top."""
    tilt = np.radians(rng.uniform(0.0, 25.0))
    phi = rng.uniform(0, 2 * np.pi)
    approach = np.array([np.sin(tilt) * np.cos(phi), np.sin(tilt) * np.sin(phi), np.cos(tilt)])
    yaw = rng.uniform(0, np.pi)
    R = _frame(approach, np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    t = np.array([top_xy[0] + rng.uniform(-0.015, 0.015), top_xy[1] + rng.uniform(-0.015, 0.015), top_z + 0.01])
    return R, t


def soft_grasp(category: str, R: np.ndarray, t: np.ndarray, centre_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The category rule of the module docstring."""
    if category == "cylindrical":
        return R, t + 0.03 * R[:, 0]
    if category == "rectangular":
        return _frame(np.array([0.0, 0.0, 1.0]), R[:, 1] if abs(R[2, 1]) < 0.99 else R[:, 2]), t.copy()
    return R, np.array([centre_xy[0], centre_xy[1], t[2]])


def make_pairs(
    objects_per_category: int = 2,
    captures_per_object: int = 5,
    pairs_per_capture: int = 3,
    image_size: int = 64,
    seed: int = 0,
    categories: tuple[str, ...] = CATEGORIES,
) -> PairsDataset:
    """A synthetic :class:`PairsDataset` (see module docstring)."""
    rng = np.random.default_rng(seed)
    depth, rigid, soft, cidx, objs, cats = [], [], [], [], [], []
    half = 0.25 * image_size * PIXEL_M
    for cat in categories:
        for k in range(objects_per_category):
            params = _object_params(cat, rng)
            name = f"{cat[:3]}_{k}"
            for _ in range(captures_per_object):
                cx, cy = rng.uniform(-half, half, 2)
                yaw = rng.uniform(0, np.pi)
                depth.append(render_depth(height_map(cat, params, cx, cy, yaw, image_size), rng))
                top_z = CAMERA_HEIGHT - top_height(cat, params)
                for _ in range(pairs_per_capture):
                    R, t = rigid_grasp(np.array([cx, cy]), top_z, rng)
                    Rs, ts = soft_grasp(cat, R, t, np.array([cx, cy]))
                    rigid.append(np.concatenate([matrix_to_quat(R), t]))
                    soft.append(np.concatenate([matrix_to_quat(Rs), ts]))
                    cidx.append(len(depth) - 1)
                    objs.append(name)
                    cats.append(cat)
    m = len(depth)
    return PairsDataset(
        rigid=np.array(rigid),
        soft=np.array(soft),
        capture_index=np.array(cidx, dtype=np.int64),
        depth=np.stack(depth),
        depth_scale=np.full(m, DEPTH_SCALE),
        object=np.array(objs),
        category=np.array(cats),
    )


def make_depth_images(n: int, image_size: int = 64, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` random single-object depth images (M, H, W) uint16 and their scales (M,)."""
    rng = np.random.default_rng(seed)
    half = 0.25 * image_size * PIXEL_M
    out = []
    for i in range(n):
        cat = CATEGORIES[i % len(CATEGORIES)]
        params = _object_params(cat, rng)
        cx, cy = rng.uniform(-half, half, 2)
        out.append(render_depth(height_map(cat, params, cx, cy, rng.uniform(0, np.pi), image_size), rng))
    return np.stack(out), np.full(n, DEPTH_SCALE)
