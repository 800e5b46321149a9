"""Synthetic camera: random table-top scenes and a D415-like depth render (open3d ray casting).

Scene (:func:`make_scene`)
--------------------------
Objects stand in their resting pose (:func:`collector.objects.resting_pose`) at random
yaw, inside a 0.24 × 0.24 m square around the base origin, footprints at least 1 cm
apart. The wrist camera looks down at the objects' centroid from
``h ~ U(0.35, 0.60)`` m above the table (raised to ``tallest + 0.25`` m for tall objects,
so nothing comes closer than a D415's minimum range), tilted from the vertical by
``U(0, 8°)`` in a random direction, image "up" within ±20° of base +y. Everything is
drawn from ``numpy.random.default_rng(seed)``; the same names and seed give the same spec.

Render (:func:`render_scene`)
-----------------------------
One ray per pixel through ``(u − ppx)/fx, (v − ppy)/fy, 1`` (the librealsense pixel
convention, so deprojection of the render is exact up to quantisation); the ray
parameter is then the z-depth. The table is a 2 cm slab of ``spec.table_size`` with its
top at z = 0. With ``spec.noise`` the D415-like model is applied, seeded from
``spec.seed``:

1. axial noise ``z += N(0, σ(z))`` with ``σ(z) = 0.2 mm + k z²``,
   ``k = subpixel / (fx · baseline) = 0.08 / (615 · 0.055 m) ≈ 2.4e-3 /m`` (stereo RMS
   error; 0.8 mm at 0.5 m);
2. invalid (0) pixels at depth discontinuities: any pixel whose 4-neighbour differs by
   more than ``max(1 cm, 3 % z)``;
3. random dropouts: 0.2 % of pixels;
4. quantisation to 1 mm units (``depth_scale`` = 0.001), also without noise.

The colour image is registered to the depth image: per-object colour (stable per name)
Lambert-shaded by the surface normal, ±3 levels of seeded pixel noise.
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Sequence

import numpy as np

from collector.camera.frame import CapturedFrame
from collector.camera.intrinsics import D415_DEPTH_SCALE, Intrinsics, d415_intrinsics
from collector.geometry import Pose, look_at, quat_from_axis_angle
from collector.objects import footprint_radius, get_object, resting_height, resting_pose
from collector.scenespec import PlacedObject, SceneSpec

CAMERA_HEIGHT_RANGE = (0.35, 0.60)  # m above the table
MIN_CLEARANCE = 0.25  # m between the tallest object top and the camera
MAX_TILT = math.radians(8.0)
MAX_IMAGE_ROLL = math.radians(20.0)
PLACEMENT_HALF_WIDTH = 0.12  # m
PLACEMENT_GAP = 0.01  # m between footprints
TABLE_THICKNESS = 0.02

NOISE_SIGMA0 = 0.0002  # m
NOISE_K = 0.08 / (615.0 * 0.055)  # 1/m: subpixel / (fx · baseline)
DISCONTINUITY_ABS = 0.01  # m
DISCONTINUITY_REL = 0.03
DROPOUT_FRACTION = 0.002
TABLE_RGB = np.array([0.62, 0.52, 0.40])


class SceneError(ValueError):
    """A scene that cannot be built (e.g. objects that do not fit); names the field."""

    def __init__(self, message: str, field: str = "objects") -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


def _as_names(object_names: str | Sequence[str]) -> list[str]:
    names = [object_names] if isinstance(object_names, str) else list(object_names)
    if not names:
        raise SceneError("at least one object name is needed")
    for n in names:
        get_object(n)  # raises UnknownObjectError naming it
    return names


def make_scene(
    object_names: str | Sequence[str],
    seed: int = 0,
    *,
    noise: bool = True,
    camera_height: float | None = None,
) -> SceneSpec:
    """A random, reproducible table-top scene with the named objects (see module doc)."""
    names = _as_names(object_names)
    seed = int(seed)
    rng = np.random.default_rng(seed)
    placed: list[tuple[str, float, float, float, float]] = []  # name, x, y, yaw, radius
    for name in names:
        r = footprint_radius(name)
        for _attempt in range(200):
            if not placed:
                x, y = rng.uniform(-0.03, 0.03, size=2)
            else:
                x, y = rng.uniform(-PLACEMENT_HALF_WIDTH, PLACEMENT_HALF_WIDTH, size=2)
            if all(math.hypot(x - px, y - py) >= r + pr + PLACEMENT_GAP
                   for _, px, py, _, pr in placed):
                break
        else:
            raise SceneError(f"cannot place {name!r} without overlap; use fewer objects")
        yaw = float(rng.uniform(-math.pi, math.pi))
        placed.append((name, float(x), float(y), yaw, r))
    objects = tuple(PlacedObject(n, resting_pose(n, x, y, yaw)) for n, x, y, yaw, _ in placed)

    tallest = max(resting_height(n) for n in names)
    h = float(rng.uniform(*CAMERA_HEIGHT_RANGE)) if camera_height is None else float(camera_height)
    h = max(h, tallest + MIN_CLEARANCE)
    target = np.array([np.mean([p[1] for p in placed]), np.mean([p[2] for p in placed]), 0.0])
    tilt = float(rng.uniform(0.0, MAX_TILT))
    azim = float(rng.uniform(-math.pi, math.pi))
    direction = np.array([math.sin(tilt) * math.cos(azim), math.sin(tilt) * math.sin(azim),
                          math.cos(tilt)])
    eye = target + h / math.cos(tilt) * direction
    roll = float(rng.uniform(-MAX_IMAGE_ROLL, MAX_IMAGE_ROLL))
    up = (-math.sin(roll), math.cos(roll), 0.0)
    T_base_camera = look_at(eye, target, up=up)
    return SceneSpec(objects=objects, T_base_camera=T_base_camera, seed=seed, noise=noise,
                     extra={"camera_height": h, "tilt": tilt})


def top_down_scene(
    placed: Sequence[tuple[str, Pose]], height: float = 0.45, seed: int = 0, noise: bool = False
) -> SceneSpec:
    """A scene with given object poses and a camera straight down from ``height`` above the
    origin (image up = base +y). Handy for tests and calibration figures."""
    objects = tuple(PlacedObject(get_object(n).name, p) for n, p in placed)
    T = look_at((0.0, 0.0, float(height)), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    return SceneSpec(objects=objects, T_base_camera=T, seed=int(seed), noise=noise)


# --------------------------------------------------------------------------- rendering


@functools.lru_cache(maxsize=128)
def _mesh_arrays(name: str) -> tuple[np.ndarray, np.ndarray]:
    mesh = get_object(name).mesh()
    return (np.ascontiguousarray(mesh.vertices, dtype=np.float32),
            np.ascontiguousarray(mesh.faces, dtype=np.uint32))


# Hue bands objects may take: reds to yellows and blues. Greens, cyans and magentas are
# kept for the operator station's overlays (Fin-ray green, CFM cyan, rigid magenta).
OBJECT_HUE_BANDS = ((0.0, 0.16), (0.58, 0.70))


def object_rgb(name: str) -> np.ndarray:
    """A stable colour in [0, 1]³ for an object name: sha1(name) → a hue in
    :data:`OBJECT_HUE_BANDS` (value 0.9, saturation 0.65)."""
    import colorsys

    h = int(hashlib.sha1(name.encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    widths = [hi - lo for lo, hi in OBJECT_HUE_BANDS]
    x = h * sum(widths)
    for (lo, _), w in zip(OBJECT_HUE_BANDS, widths, strict=True):
        if x <= w:
            hue = lo + x
            break
        x -= w
    else:  # pragma: no cover - h ≤ 1 always lands in a band
        hue = OBJECT_HUE_BANDS[-1][1]
    return np.array(colorsys.hsv_to_rgb(hue, 0.65, 0.9))


def _table_arrays(size: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    box = trimesh.creation.box(extents=(size[0], size[1], TABLE_THICKNESS))
    box.apply_translation((0.0, 0.0, -TABLE_THICKNESS / 2))
    return np.asarray(box.vertices, np.float32), np.asarray(box.faces, np.uint32)


def render_scene(spec: SceneSpec, intrinsics: Intrinsics | None = None) -> CapturedFrame:
    """Render ``spec`` to a :class:`CapturedFrame` (D415-like; see the module docstring)."""
    import open3d as o3d

    intr = intrinsics or d415_intrinsics()
    scene = o3d.t.geometry.RaycastingScene()
    tv, tf = _table_arrays(tuple(spec.table_size))
    table_id = scene.add_triangles(o3d.core.Tensor(tv), o3d.core.Tensor(tf))
    ids: dict[int, int] = {table_id: 0}
    colours = [TABLE_RGB]
    for k, obj in enumerate(spec.objects):
        v, f = _mesh_arrays(obj.name)
        vw = obj.pose.transform_points(v).astype(np.float32)
        gid = scene.add_triangles(o3d.core.Tensor(vw), o3d.core.Tensor(f))
        ids[gid] = k + 1
        colours.append(object_rgb(obj.name))

    X, Y = intr.pixel_rays()
    d_cam = np.stack([X, Y, np.ones_like(X)], axis=-1).reshape(-1, 3).astype(np.float64)
    R = spec.T_base_camera.rotation
    d_world = d_cam @ R.T
    origin = np.broadcast_to(spec.T_base_camera.xyz, d_world.shape)
    rays = np.concatenate([origin, d_world], axis=1).astype(np.float32)
    ans = scene.cast_rays(o3d.core.Tensor(rays))
    t_hit = ans["t_hit"].numpy().reshape(intr.shape)
    gids = ans["geometry_ids"].numpy().reshape(intr.shape)
    normals = ans["primitive_normals"].numpy().reshape(intr.shape + (3,))

    hit = np.isfinite(t_hit)
    z = np.where(hit, t_hit, 0.0).astype(np.float64)  # ray z-component is 1 in camera frame
    lut = np.zeros(int(max(ids)) + 2, dtype=np.uint8)
    for gid, lab in ids.items():
        lut[gid] = lab
    labels = np.where(hit, lut[np.clip(gids, 0, len(lut) - 1)], 0).astype(np.uint8)

    rng = np.random.default_rng(np.random.SeedSequence([int(spec.seed) & 0xFFFFFFFF, 0x5EED]))
    invalid = ~hit
    if spec.noise:
        sigma = NOISE_SIGMA0 + NOISE_K * z * z
        z = z + rng.standard_normal(z.shape) * sigma
        invalid |= _discontinuities(np.where(hit, t_hit, np.inf))
        invalid |= rng.random(z.shape) < DROPOUT_FRACTION
    units = np.rint(z / D415_DEPTH_SCALE)
    invalid |= (units <= 0) | (units > 65535)
    depth = np.where(invalid, 0, units).astype(np.uint16)

    # colour: Lambert with a head light (light from the camera), ambient 0.35
    view = d_world.reshape(intr.shape + (3,))
    view = view / np.linalg.norm(view, axis=-1, keepdims=True)
    lambert = np.abs(np.sum(normals * view, axis=-1))
    shade = np.where(hit, 0.35 + 0.65 * lambert, 0.0)
    palette = np.stack(colours)
    rgb = palette[labels] * shade[..., None]
    rgb = np.where(hit[..., None], rgb, 0.0) * 255.0
    if spec.noise:
        rgb = rgb + rng.integers(-3, 4, size=rgb.shape)
    color = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)

    return CapturedFrame(
        depth=depth,
        color=color,
        intrinsics=intr,
        depth_scale=D415_DEPTH_SCALE,
        T_base_camera=spec.T_base_camera,
        scene_spec=spec,
        source="synthetic",
        labels=labels,
    )


def _discontinuities(z: np.ndarray) -> np.ndarray:
    """Pixels whose 4-neighbour depth differs by more than max(1 cm, 3 % z) (inf = miss)."""
    thr = np.maximum(DISCONTINUITY_ABS, DISCONTINUITY_REL * np.where(np.isfinite(z), z, 0.0))
    out = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        dv = np.abs(np.diff(z, axis=0))
        dh = np.abs(np.diff(z, axis=1))
    dv = np.where(np.isnan(dv), 0.0, dv)  # inf − inf: both missed, no edge
    dh = np.where(np.isnan(dh), 0.0, dh)
    jv = dv > np.minimum(thr[:-1], thr[1:])
    jh = dh > np.minimum(thr[:, :-1], thr[:, 1:])
    out[:-1] |= jv
    out[1:] |= jv
    out[:, :-1] |= jh
    out[:, 1:] |= jh
    return out


def yaw_pose(x: float, y: float, z: float, yaw: float) -> Pose:
    """A pose at (x, y, z) turned by ``yaw`` about base z."""
    return Pose(quat_from_axis_angle((0, 0, 1), yaw), np.array([x, y, z], dtype=float))
