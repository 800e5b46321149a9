"""Point clouds from depth frames: deprojection, workspace crop, voxels, normals, table, objects.

All clouds are in the **camera frame** (OpenCV: x right, y down, z forward), metres.

* Deprojection (librealsense convention, see :mod:`collector.camera.intrinsics`):
  ``z = depth · depth_scale``, ``x = z · (u − ppx)/fx``, ``y = z · (v − ppy)/fy``
  (undistorted rays when the intrinsics carry distortion coefficients); depth 0 = invalid.
* Crop ``lims = (xmin, xmax, ymin, ymax, zmin, zmax)`` as AnyGrasp's ``get_grasp``: a
  point is kept when ``xmin ≤ x ≤ xmax`` and so on, camera frame.
* Voxel downsampling: points are binned in cubes of edge ``voxel`` anchored at
  ``(xmin, ymin, zmin)``; each occupied cube gives the mean of its points and colours
  (and the label of one of its points).
* Normals: PCA of the ``knn`` nearest neighbours within ``3·voxel`` (open3d), flipped so
  ``n · (0 − p) ≥ 0`` — they face the camera at the origin.
* Table: RANSAC plane ``n · p + d = 0`` among planes whose normal is within
  ``max_tilt_deg`` of the optical axis, refined by least squares on its inliers,
  oriented so ``d > 0`` (camera side positive). Points with signed height
  ``n · p + d ≤ distance`` (on or under the table) are table.
* Objects: Euclidean clustering (DBSCAN, ``eps``, ``min_points``) of the non-table
  points, largest first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collector.camera.frame import CapturedFrame
from collector.camera.intrinsics import Intrinsics
from collector.geometry import Pose

Lims = tuple[float, float, float, float, float, float]

DEFAULT_LIMS: Lims = (-0.20, 0.20, -0.16, 0.16, 0.10, 0.75)
"""Workspace in front of the wrist camera (camera frame, m): ±20 cm × ±16 cm around the
optical axis, 10–75 cm deep — the table and objects of a top-down view from 0.35–0.6 m."""
DEFAULT_VOXEL = 0.003  # m
DEFAULT_KNN = 20
CONTOUR_KNN = 12  # neighbours for the PCA normals of contour voxels
NORMAL_STENCIL = 1.5  # image-normal stencil half-width, in voxels


class CloudError(ValueError):
    """Bad input to a point-cloud function; ``field`` names it."""

    def __init__(self, message: str, field: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


@dataclass(frozen=True, eq=False)
class PointCloud:
    """points float32 (N, 3); colors float32 (N, 3) in [0, 1]; normals float32 (N, 3) or
    None; labels uint8 (N,) or None (instance ids of synthetic frames, 0 = table)."""

    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray | None = None
    labels: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.points)
        if self.points.ndim != 2 or self.points.shape[1] != 3:
            raise CloudError(f"expected (N, 3), got {self.points.shape}", "points")
        if self.colors.shape != (n, 3):
            raise CloudError(f"expected ({n}, 3), got {self.colors.shape}", "colors")
        if self.normals is not None and self.normals.shape != (n, 3):
            raise CloudError(f"expected ({n}, 3), got {self.normals.shape}", "normals")
        if self.labels is not None and self.labels.shape != (n,):
            raise CloudError(f"expected ({n},), got {self.labels.shape}", "labels")

    def __len__(self) -> int:
        return int(len(self.points))

    def select(self, mask_or_index: np.ndarray) -> PointCloud:
        """The sub-cloud of a boolean mask or an index array."""
        m = mask_or_index
        return PointCloud(
            self.points[m],
            self.colors[m],
            None if self.normals is None else self.normals[m],
            None if self.labels is None else self.labels[m],
        )

    def transformed(self, T: Pose) -> PointCloud:
        """The cloud in another frame: ``p' = R p + t``, ``n' = R n`` (e.g. T_base_camera)."""
        R = T.rotation.astype(np.float32)
        pts = self.points @ R.T + T.xyz.astype(np.float32)
        nrm = None if self.normals is None else self.normals @ R.T
        return PointCloud(pts.astype(np.float32), self.colors, nrm, self.labels)

    def to_open3d(self):
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.points.astype(np.float64)))
        pc.colors = o3d.utility.Vector3dVector(self.colors.astype(np.float64))
        if self.normals is not None:
            pc.normals = o3d.utility.Vector3dVector(self.normals.astype(np.float64))
        return pc


def _check_lims(lims: Sequence[float]) -> np.ndarray:
    a = np.asarray(lims, dtype=float).reshape(-1)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise CloudError("expected 6 finite numbers (xmin, xmax, ymin, ymax, zmin, zmax)", "lims")
    if a[0] >= a[1] or a[2] >= a[3] or a[4] >= a[5]:
        raise CloudError(f"each min must be below its max, got {a.tolist()}", "lims")
    return a


# --------------------------------------------------------------------------- deprojection


def depth_to_points(
    depth: np.ndarray,
    intrinsics: Intrinsics,
    depth_scale: float,
    *,
    organized: bool = False,
) -> np.ndarray:
    """Camera-frame points of a uint16 depth image.

    Returns the valid pixels' points as float32 (N, 3) in row-major pixel order, or with
    ``organized=True`` an (H, W, 3) array with NaN at invalid (0) pixels.
    """
    if not isinstance(depth, np.ndarray) or depth.ndim != 2:
        raise CloudError("expected a 2-D depth image", "depth")
    if depth.shape != intrinsics.shape:
        raise CloudError(f"shape {depth.shape} does not match intrinsics {intrinsics.shape}",
                         "depth")
    if not 0 < depth_scale < 1:
        raise CloudError(f"must be in (0, 1), got {depth_scale}", "depth_scale")
    X, Y = intrinsics.pixel_rays()
    z = depth.astype(np.float32) * np.float32(depth_scale)
    if organized:
        out = np.stack([X * z, Y * z, z], axis=-1)
        out[depth == 0] = np.nan
        return out
    valid = depth != 0
    zv = z[valid]
    return np.stack([X[valid] * zv, Y[valid] * zv, zv], axis=1)


# --------------------------------------------------------------------------- cloud


def voxel_downsample(
    points: np.ndarray,
    voxel: float,
    *extra: np.ndarray,
    origin: Sequence[float] | None = None,
) -> tuple[np.ndarray, ...]:
    """Mean of the points (and of each float ``extra`` array) per voxel of edge ``voxel``.

    Integer ``extra`` arrays (labels) take the value of one point of the voxel. Voxels are
    ordered by their (x, y, z) index. Returns ``(points, *extra)``.
    """
    if voxel <= 0:
        raise CloudError(f"must be > 0, got {voxel}", "voxel")
    if len(points) == 0:
        return (points, *extra)
    o = np.asarray(origin, dtype=np.float32) if origin is not None else points.min(axis=0)
    idx = np.floor((points - o) / np.float32(voxel)).astype(np.int64)
    idx -= idx.min(axis=0)
    dims = idx.max(axis=0) + 1
    key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    n_keys = int(dims[0] * dims[1] * dims[2])
    if n_keys <= 8_000_000:
        counts = np.bincount(key, minlength=n_keys)
        occupied = np.flatnonzero(counts)
        lut = np.empty(n_keys, dtype=np.int64)
        lut[occupied] = np.arange(len(occupied))
        inv = lut[key]
        cnt = counts[occupied].astype(np.float64)
    else:
        _, inv, cnt = np.unique(key, return_inverse=True, return_counts=True)
        cnt = cnt.astype(np.float64)
    m = len(cnt)

    def mean(a: np.ndarray) -> np.ndarray:
        cols = [np.bincount(inv, weights=a[:, j], minlength=m) / cnt for j in range(a.shape[1])]
        return np.stack(cols, axis=1).astype(a.dtype)

    out: list[np.ndarray] = [mean(points)]
    for a in extra:
        if np.issubdtype(a.dtype, np.floating):
            out.append(mean(a if a.ndim == 2 else a[:, None]).reshape((m,) + a.shape[1:]))
        else:
            lab = np.zeros((m,) + a.shape[1:], dtype=a.dtype)
            lab[inv] = a
            out.append(lab)
    return tuple(out)


def estimate_normals(points: np.ndarray, radius: float, knn: int = DEFAULT_KNN) -> np.ndarray:
    """Unit normals by PCA of up to ``knn`` neighbours within ``radius``, facing the origin."""
    import open3d as o3d

    if len(points) == 0:
        return np.zeros((0, 3), dtype=np.float32)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=knn))
    n = np.asarray(pc.normals, dtype=np.float32)
    flip = np.einsum("ij,ij->i", n, points) > 0  # n · (0 − p) < 0 → points away from camera
    n[flip] *= -1
    return n


def image_normals(points_hw: np.ndarray, step: int) -> np.ndarray:
    """Per-pixel normals of an organized (H, W, 3) cloud (NaN = invalid), see
    :func:`_image_normals_planar`; returns (H, W, 3) float32, NaN where undefined."""
    P = np.asarray(points_hw, dtype=np.float32)
    nx, ny, nz = _image_normals_planar(P[..., 0], P[..., 1], P[..., 2], step)
    return np.stack([nx, ny, nz], axis=-1)


def _image_normals_planar(
    px: np.ndarray, py: np.ndarray, pz: np.ndarray, step: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n = (P[v+s, u] − P[v−s, u]) × (P[v, u+s] − P[v, u−s])`` per pixel, unnormalised
    (its length grows with the patch area); NaN where a stencil pixel is invalid, at the
    border, or where the stencil spans a depth step steeper than 3:1 (|Δz| > 3 |Δx| or
    3 |Δy|). With OpenCV axes (x right, y down) it faces the camera for a surface seen
    from the front."""
    s = max(1, int(step))
    h, w = pz.shape
    out = [np.full((h, w), np.nan, dtype=np.float32) for _ in range(3)]
    if min(h, w) <= 2 * s:
        return out[0], out[1], out[2]
    c = (slice(s, -s), slice(s, -s))
    dvx = px[2 * s:, s:-s] - px[: -2 * s, s:-s]
    dvy = py[2 * s:, s:-s] - py[: -2 * s, s:-s]
    dvz = pz[2 * s:, s:-s] - pz[: -2 * s, s:-s]
    dux = px[s:-s, 2 * s:] - px[s:-s, : -2 * s]
    duy = py[s:-s, 2 * s:] - py[s:-s, : -2 * s]
    duz = pz[s:-s, 2 * s:] - pz[s:-s, : -2 * s]
    with np.errstate(invalid="ignore"):
        jump = (np.abs(dvz) > 3 * np.abs(dvy)) | (np.abs(duz) > 3 * np.abs(dux))
    nx = dvy * duz - dvz * duy
    ny = dvz * dux - dvx * duz
    nz = dvx * duy - dvy * dux
    nx[jump] = np.nan  # only nx: callers tell a step (nx NaN, ny finite) from invalid pixels
    out[0][c], out[1][c], out[2][c] = nx, ny, nz
    return out[0], out[1], out[2]


def frame_to_cloud(
    frame: CapturedFrame,
    lims: Sequence[float] | None = DEFAULT_LIMS,
    voxel: float | None = DEFAULT_VOXEL,
    *,
    normals: bool | str = True,
    knn: int = DEFAULT_KNN,
) -> PointCloud:
    """Cropped (``lims``; None = no crop), voxel-downsampled (``voxel``; None = every
    pixel) camera-frame cloud of ``frame`` with colours in [0, 1], labels when the frame has
    them, and camera-facing unit normals.

    ``normals``: ``True``/``"image"`` (default, fast) — image-space normals
    (:func:`image_normals`, stencil half-width :data:`NORMAL_STENCIL` voxels, in pixels at
    the median depth; stencils may use valid pixels outside the crop) summed over each
    voxel's pixels and normalised; a voxel with a stencil across a depth step (steep
    sides, silhouettes) or without any valid stencil gets a PCA normal (:func:`pca_normals_at`, ``knn``
    neighbours within 3 voxels); ``"pca"`` — PCA of
    ``knn`` neighbours (:func:`estimate_normals`); ``False`` — none.
    """
    mode = "image" if normals is True else normals
    if mode not in ("image", "pca", False, None):
        raise CloudError(f"must be True, False, 'image' or 'pca', got {normals!r}", "normals")
    intr = frame.intrinsics
    depth = frame.depth
    scale = np.float32(frame.depth_scale)
    X, Y = intr.pixel_rays()
    lim = _check_lims(lims) if lims is not None else None
    invalid = depth == 0
    zimg = depth.astype(np.float32) * scale
    zimg[invalid] = np.nan  # NaN propagates: comparisons below are False at invalid pixels
    px = X * zimg
    py = Y * zimg
    if lim is not None:
        with np.errstate(invalid="ignore"):
            # z limits in depth units; 1e-3 units (1 µm) of slack absorbs float32 round-off
            lo = max(1, int(np.ceil(lim[4] / scale - 1e-3)))
            hi = min(65535, int(np.floor(lim[5] / scale + 1e-3)))
            keep = (depth >= lo) & (depth <= hi)
            keep &= (px >= np.float32(lim[0])) & (px <= np.float32(lim[1]))
            keep &= (py >= np.float32(lim[2])) & (py <= np.float32(lim[3]))
    else:
        keep = ~invalid
    ii = np.flatnonzero(keep)
    x = px.reshape(-1)[ii]
    y = py.reshape(-1)[ii]
    z = zimg.reshape(-1)[ii]
    if frame.color is not None:
        rgb = frame.color.reshape(-1, 3)[ii]
    else:
        rgb = np.full((len(ii), 3), 128, dtype=np.uint8)
    labels = frame.labels.reshape(-1)[ii] if frame.labels is not None else None
    n_pix = None
    if mode == "image" and len(ii):
        z_med = float(np.median(z[:: max(1, len(z) // 5000)]))
        step = max(1, round(NORMAL_STENCIL * (voxel or 0.002) * intr.fx / max(z_med, 1e-3)))
        planes = _image_normals_planar(px, py, zimg, step)
        # a stencil across a step leaves NaN in nx; NaN from an invalid neighbour too —
        # only the former marks a contour voxel (PCA below)
        finite_y = np.isfinite(planes[1].reshape(-1)[ii])
        jump_pix = ~np.isfinite(planes[0].reshape(-1)[ii]) & finite_y
        n_pix = [np.nan_to_num(p.reshape(-1)[ii], copy=False) for p in planes]
        # pixels whose stencil is invalid contribute 0 to their voxel's sum
    if voxel is not None and len(ii):
        inv, m = _voxel_index(x, y, z, float(voxel), None if lim is None else lim[[0, 2, 4]])
        cnt = np.bincount(inv, minlength=m)

        def vsum(c: np.ndarray) -> np.ndarray:
            return np.bincount(inv, weights=c, minlength=m)

        pts = (np.stack([vsum(x), vsum(y), vsum(z)], axis=1) / cnt[:, None]).astype(np.float32)
        cols = _voxel_colour_means(rgb, inv, m, cnt)
        if labels is not None:
            lab = np.zeros(m, dtype=labels.dtype)
            lab[inv] = labels
            labels = lab
        if n_pix is not None:
            n_sum = np.stack([vsum(c) for c in n_pix], axis=1).astype(np.float32)
            contour = np.bincount(inv, weights=jump_pix, minlength=m) > 0
            n_sum[contour] = 0.0  # → PCA normal in _finish_normals
    else:
        pts = np.stack([x, y, z], axis=1)
        cols = rgb.astype(np.float32) * np.float32(1 / 255)
        if n_pix is not None:
            n_sum = np.stack(n_pix, axis=1)
            n_sum[jump_pix] = 0.0
    nrm = None
    if mode == "image" and n_pix is not None:
        nrm = _finish_normals(pts, n_sum, 3.0 * (voxel or 0.002), knn)
    elif mode == "pca" or (mode == "image" and len(pts) == 0):
        nrm = estimate_normals(pts, 3.0 * (voxel or 0.002), knn)
    return PointCloud(pts, cols, nrm, labels)


def _voxel_colour_means(rgb: np.ndarray, inv: np.ndarray, m: int, cnt: np.ndarray) -> np.ndarray:
    """Mean colour in [0, 1] per voxel. The three 8-bit channels are packed into one
    float64, ``r + g·2^17 + b·2^34``, whose bincount sum is exact while a voxel holds at
    most 514 pixels (255 · 514 < 2^17; total < 2^53); larger voxels sum per channel."""
    if int(cnt.max()) <= 514:
        packed = rgb.astype(np.int64) @ np.array([1, 1 << 17, 1 << 34], dtype=np.int64)
        tot = np.bincount(inv, weights=packed.astype(np.float64), minlength=m).astype(np.int64)
        sums = np.stack([tot & 0x1FFFF, (tot >> 17) & 0x1FFFF, tot >> 34], axis=1)
    else:
        sums = np.stack([np.bincount(inv, weights=rgb[:, j], minlength=m) for j in range(3)],
                        axis=1)
    return (sums / (255.0 * cnt[:, None])).astype(np.float32)


def _voxel_index(
    x: np.ndarray, y: np.ndarray, z: np.ndarray, voxel: float, origin: np.ndarray | None = None
) -> tuple[np.ndarray, int]:
    """Dense voxel index (0..m−1, ordered by (ix, iy, iz)) of each point, and m. Cubes are
    anchored at ``origin`` (lims minima), else at a multiple of ``voxel`` below the data."""
    inv_v = np.float32(1.0 / voxel)
    cols = []
    dims = []
    for k, a in enumerate((x, y, z)):
        o = np.floor(a.min() * inv_v) * voxel if origin is None else origin[k]
        i = np.floor((a - np.float32(o)) * inv_v).astype(np.int64)
        i -= int(i.min())  # compact key space; the grouping is fixed by the anchor
        cols.append(i)
        dims.append(int(i.max()) + 1)
    key = (cols[0] * dims[1] + cols[1]) * dims[2] + cols[2]
    n_keys = dims[0] * dims[1] * dims[2]
    if n_keys <= 16_000_000:
        counts = np.bincount(key, minlength=n_keys)
        occupied = np.flatnonzero(counts)
        lut = np.empty(n_keys, dtype=np.int64)
        lut[occupied] = np.arange(len(occupied))
        return lut[key], len(occupied)
    uniq, inv = np.unique(key, return_inverse=True)
    return inv, len(uniq)


def _finish_normals(pts: np.ndarray, n_sum: np.ndarray, radius: float, knn: int) -> np.ndarray:
    """Normalise summed normals and orient them to the camera; voxels without a valid
    stencil (steep sides, silhouettes) get PCA normals of their neighbourhood."""
    norm = np.linalg.norm(n_sum, axis=1)
    ok = norm > 1e-12
    n = np.empty_like(n_sum)
    n[ok] = n_sum[ok] / norm[ok, None]
    if not np.all(ok):
        n[~ok] = pca_normals_at(pts, np.flatnonzero(~ok), radius, min(knn, CONTOUR_KNN))
    flip = np.einsum("ij,ij->i", n, pts) > 0
    n[flip] *= -1
    return n.astype(np.float32)


def pca_normals_at(points: np.ndarray, index: np.ndarray, radius: float, knn: int = DEFAULT_KNN
                   ) -> np.ndarray:
    """PCA normals (smallest-eigenvalue direction of the neighbour covariance, up to ``knn``
    neighbours within ``radius``) of ``points[index]``; −p/|p| where fewer than 3 neighbours."""
    from scipy.spatial import cKDTree

    q = points[index].astype(np.float64)
    out = -q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-9)
    if len(index) == 0 or len(points) < 3:
        return out.astype(np.float32)
    tree = cKDTree(points, balanced_tree=False, compact_nodes=False)  # faster build
    k = min(knn, len(points))
    dist, nb = tree.query(q, k=k, distance_upper_bound=radius)
    found = np.isfinite(dist)
    nb = np.where(found, nb, 0)
    w = found.astype(np.float64)
    cnt = w.sum(axis=1)
    c = [points[nb, j].astype(np.float64) for j in range(3)]  # (m, k) each
    d = []
    for cj in c:
        mean = (cj * w).sum(axis=1) / np.maximum(cnt, 1)
        d.append((cj - mean[:, None]) * w)
    cov = np.empty((len(q), 3, 3))
    for i in range(3):
        for j in range(i, 3):
            cov[:, i, j] = cov[:, j, i] = (d[i] * d[j]).sum(axis=1)
    _, vecs = np.linalg.eigh(cov)
    good = cnt >= 3
    out[good] = vecs[good, :, 0]
    return out.astype(np.float32)


# --------------------------------------------------------------------------- table


@dataclass(frozen=True, eq=False)
class TableRemoval:
    """Result of :func:`remove_table`. ``plane`` = (a, b, c, d), unit normal, d > 0."""

    objects: PointCloud
    table: PointCloud
    plane: np.ndarray
    table_mask: np.ndarray  # (N,) True for table (and under-table) points of the input
    heights: np.ndarray  # (N,) signed distance above the plane, m


def fit_table_plane(
    points: np.ndarray,
    distance: float = 0.004,
    iterations: int = 200,
    seed: int = 0,
    max_tilt_deg: float = 45.0,
    sample: int = 4000,
) -> np.ndarray:
    """RANSAC plane (a, b, c, d) with unit normal facing the camera (d > 0); see module doc."""
    n_pts = len(points)
    if n_pts < 3:
        raise CloudError(f"need at least 3 points to fit the table, got {n_pts}", "points")
    rng = np.random.default_rng(seed)
    P = points.astype(np.float64)
    S = P[rng.choice(n_pts, size=min(sample, n_pts), replace=False)]
    tri = rng.integers(0, n_pts, size=(iterations, 3))
    a, b, c = P[tri[:, 0]], P[tri[:, 1]], P[tri[:, 2]]
    nrm = np.cross(b - a, c - a)
    norm = np.linalg.norm(nrm, axis=1)
    ok = norm > 1e-12
    nrm[ok] /= norm[ok, None]
    cos_tilt = np.cos(np.radians(max_tilt_deg))
    ok &= np.abs(nrm[:, 2]) >= cos_tilt
    if not np.any(ok):
        raise CloudError("no table-like plane found (is the camera looking at a table?)",
                         "points")
    nrm, a = nrm[ok], a[ok]
    d = -np.einsum("ij,ij->i", nrm, a)
    dist = np.abs(S @ nrm.T + d)  # (sample, planes)
    score = (dist <= distance).sum(axis=0)
    best = int(np.argmax(score))
    n, dd = nrm[best], d[best]
    # least-squares refinement on the inliers (two rounds)
    for _ in range(2):
        inl = np.abs(P @ n + dd) <= distance
        if inl.sum() < 3:
            break
        Q = P[inl]
        c0 = Q.mean(axis=0)
        _, _, vt = np.linalg.svd(Q - c0, full_matrices=False)
        n = vt[2]
        dd = -float(n @ c0)
    if dd < 0:
        n, dd = -n, -dd
    return np.array([n[0], n[1], n[2], dd])


def remove_table(
    cloud: PointCloud,
    distance: float = 0.005,
    *,
    plane: np.ndarray | None = None,
    iterations: int = 200,
    seed: int = 0,
    max_tilt_deg: float = 45.0,
) -> TableRemoval:
    """Split ``cloud`` into table and objects (points more than ``distance`` above the
    table plane, on the camera side). ``plane`` skips the fit (e.g. a known table)."""
    if plane is None:
        plane = fit_table_plane(cloud.points, distance=min(distance, 0.004),
                                iterations=iterations, seed=seed, max_tilt_deg=max_tilt_deg)
    plane = np.asarray(plane, dtype=float)
    h = cloud.points.astype(np.float64) @ plane[:3] + plane[3]
    table = h <= distance
    return TableRemoval(cloud.select(~table), cloud.select(table), plane, table, h)


def table_plane_from_pose(T_base_camera: Pose) -> np.ndarray:
    """The base-frame table z = 0 as a camera-frame plane (a, b, c, d), d > 0."""
    T_cb = T_base_camera.inverse()
    n = T_cb.rotation[:, 2]  # base z in the camera frame
    p0 = T_cb.xyz  # base origin in the camera frame
    d = -float(n @ p0)
    if d < 0:
        n, d = -n, -d
    return np.array([n[0], n[1], n[2], d])


# --------------------------------------------------------------------------- objects


def cluster_labels(cloud: PointCloud, eps: float = 0.01, min_points: int = 20) -> np.ndarray:
    """DBSCAN cluster id per point (−1 = noise), ids renumbered by size, largest = 0."""
    import open3d as o3d

    if len(cloud) == 0:
        return np.zeros(0, dtype=np.int64)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.points.astype(np.float64)))
    lab = np.asarray(pc.cluster_dbscan(eps=eps, min_points=min_points), dtype=np.int64)
    out = np.full_like(lab, -1)
    if lab.max(initial=-1) < 0:
        return out
    ids, counts = np.unique(lab[lab >= 0], return_counts=True)
    order = ids[np.lexsort((ids, -counts))]
    for new, old in enumerate(order):
        out[lab == old] = new
    return out


def segment_objects(
    cloud: PointCloud,
    eps: float = 0.01,
    min_points: int = 20,
    *,
    table_removed: bool = False,
    distance: float = 0.005,
) -> list[PointCloud]:
    """Object clouds, largest first. Removes the table first unless ``table_removed``."""
    objs = cloud if table_removed else remove_table(cloud, distance).objects
    lab = cluster_labels(objs, eps, min_points)
    return [objs.select(lab == k) for k in range(int(lab.max(initial=-1)) + 1)]


def frame_to_object_clouds(
    frame: CapturedFrame,
    lims: Sequence[float] | None = DEFAULT_LIMS,
    voxel: float | None = DEFAULT_VOXEL,
) -> list[PointCloud]:
    """Convenience: :func:`frame_to_cloud` → :func:`segment_objects`."""
    return segment_objects(frame_to_cloud(frame, lims, voxel))
