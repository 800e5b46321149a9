"""Built-in rigid grasp detector: a GPD-style antipodal sampler behind AnyGrasp's call.

``AntipodalDetector().get_grasp(points, colors, lims, ...) -> (GraspGroup, cloud)``, with
points in metres in the **camera frame** (OpenCV: x right, y down, z forward) and grasps
returned in the same frame (GraspNet gripper frame: x approach, y closing, z thickness).

Pipeline (all steps vectorised with numpy; a KD-tree answers the neighbourhood queries):

1. **Clean**: drop non-finite rows; crop to ``lims = [xmin, xmax, ymin, ymax, zmin, zmax]``.
2. **Voxelise** (``voxel_size``, :func:`collector.scene.voxel_downsample`).
3. **Object mask**: the table is the dominant plane ``n·p + d = 0``
   (:func:`find_table_plane`: seeded RANSAC, least-squares refined, ``n`` towards the
   camera) with almost no points behind it; object points lie more than
   ``table_clearance`` in front of it. A known plane can be passed (``table_plane``); it
   is refined on its inliers. **Normals** of the object points: PCA (open3d, hybrid
   radius search, :func:`collector.scene.estimate_normals`), facing the camera.
   **Occlusion**: :func:`occlusion_shadows` adds the surface of the camera's shadow behind
   each silhouette (a single view cannot see what is behind it; the detector treats it as
   solid); silhouette points themselves are edges and never contacts. An object thinner
   than the depth-jump threshold (a 10 mm plate) shows no jump at its edge: its silhouette
   is found against the table instead (``thin_silhouettes``), and its shadow gets half
   steps over the first 15 mm so its side walls carry several contact samples.
4. **Seeds**: object points, one per ``seed_spacing`` cell, ``num_seeds`` drawn with a
   seeded RNG.
5. **Local frames**: for each seed, the normal covariance ``M = Σ nᵢ nᵢᵀ`` over neighbours
   within ``frame_radius``; its largest eigenvector is the surface normal ``n``, its
   smallest the curvature axis ``a`` (e.g. a cylinder's axis). ``num_spins`` frames turn
   ``a`` about ``n`` by k·π/num_spins (flat faces have no curvature axis).
6. **Hand search**: for ``num_rotations`` angles ``θ`` about the frame axis ``z``,
   approach ``x = −(cos θ n + sin θ (z × n))``, closing ``y = z × x``; for each of
   ``placements`` offsets ``y₀`` of the open hand (aperture ``max_width``) along ``y``,
   plus (``centre_placement``) the offset centring the hand on the object points within
   reach (:func:`centred_placement`; an object nearly as wide as the aperture fits only
   there).
   The parallel-jaw box model (grasp frame, tips at ``x = s``):
   fingers ``x ∈ (s − L, s)``, ``|y − y₀| ∈ (W/2, W/2 + f)``, palm ``x ∈ (s − L − p, s − L]``
   spanning both fingers, and an approach corridor of the palm's cross-section behind it;
   all ``|z| < h/2`` (``L`` = 60 mm finger length, ``f`` = 10 mm finger width, ``h`` = 20 mm).
   **Deepening**: pushing the hand forward along ``x`` until something would collide
   gives ``s* = min(min x over finger-band points, min x over palm-band points + L)``
   (and the table: the open hand stays ``table_margin`` above it);
   the tips stop at ``s = min(s*, x_top + max_depth)`` where ``x_top`` is the first enclosed
   surface; ``depth = s − x_top`` must be ≥ ``min_depth``.
7. **Closing**: the enclosed points (between the open fingers, ``x < s``) span
   ``[y_min, y_max]``; the grasp is re-centred there, ``width = y_max − y_min + 2·margin``
   (≤ ``max_width``; the margin may shrink to ``min_width_margin`` per side to fit,
   by default it does not: a partial view under-estimates spans), centre
   ``t = o + x_top·x + y_c·y``.
8. **Antipodal test**: each finger's contact is the enclosed point within ``contact_band``
   of its extreme that maximises ``cos θ − w·|x − x_mid|`` (``cos θ``: alignment of its
   normal with the finger's push direction, ``+y`` on the right, ``−y`` on the left;
   ``x_mid`` the middle of the grasped depth, ``w = mid_depth_weight`` per metre: edges
   make poor contacts). With ``θ_i`` the angle between the contact
   normal and that direction, ``μ_min = max(tan θ_left, tan θ_right)`` is the smallest
   Coulomb friction coefficient that holds the grasp; grasps with ``μ_min > mu_max`` are
   dropped. **Score = 1.1 − μ_min** (GraspNet-style).
9. **Collision** with the scene: the table analytically (every vertex of the gripper,
   including a Franka-hand-sized housing behind the palm, at least ``table_margin`` in
   front of the plane), everything else by the final boxes against the cloud
   (``collision_detection``, checked lazily inside the greedy NMS); grasp centres filtered
   to ``lims``; NMS (3 cm / 30°); sorted by score; at most ``max_grasps``.

Bad input (empty cloud, only NaN, nothing inside ``lims``, nothing left after table
removal) gives an empty ``GraspGroup``; the reason is logged and kept in
``detector.last_reason``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from collector.grasping import grippers
from collector.grasping.graspgroup import GraspGroup
from collector.scene import estimate_normals, voxel_downsample

log = logging.getLogger("collector.grasping")

NO_CROP_LIMS = (-1.0, 1.0, -1.0, 1.0, 0.0, 2.0)  # lims=None: keep everything 0–2 m ahead


@dataclass
class ProcessedCloud:
    """The cloud the detector worked on (camera frame): what ``get_grasp`` returns beside grasps.

    ``object_mask`` marks points kept after table removal; ``table_plane`` is ``(n, d)`` with
    ``n·p + d = 0`` and ``n`` pointing towards the camera, or ``None`` when no table was found.
    """

    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    object_mask: np.ndarray
    table_plane: tuple[np.ndarray, float] | None = None

    def __len__(self) -> int:
        return int(self.points.shape[0])

    @classmethod
    def empty(cls) -> ProcessedCloud:
        z = np.zeros((0, 3), np.float32)
        return cls(z, z.copy(), z.copy(), np.zeros(0, bool))


@dataclass(frozen=True)
class DetectorConfig:
    """Parameters of :class:`AntipodalDetector` (metres, radians)."""

    voxel_size: float = 0.004
    normal_radius: float = 0.012
    normal_max_nn: int = 30
    table_distance: float = 0.004
    table_clearance: float = 0.005
    table_iterations: int = 120
    num_seeds: int = 140
    dense_factor: int = 3
    seed_spacing: float = 0.006
    frame_radius: float = 0.012
    frame_neighbours: int = 24
    num_rotations: int = 9
    num_spins: int = 4
    rotation_range: float = np.deg2rad(80.0)
    placements: tuple[float, ...] = (-0.015, 0.0, 0.015)
    centre_placement: bool = True
    max_view_angle: float = np.deg2rad(75.0)
    hand_radius: float = 0.12
    hand_neighbours: int = 768
    slab_neighbours: int = 320
    max_width: float = grippers.MAX_WIDTH
    finger_width: float = grippers.FINGER_WIDTH
    finger_length: float = grippers.FINGER_LENGTH
    height: float = grippers.HEIGHT
    palm_thickness: float = grippers.PALM_THICKNESS
    min_depth: float = 0.005
    max_depth: float = 0.04
    width_margin: float = 0.008
    min_width_margin: float = 0.008  # = width_margin: tighter clearance penetrated (see notes)
    min_width: float = 0.01
    contact_band: float = 0.003
    mid_depth_weight: float = 1.0
    tip_margin: float = 0.002
    min_enclosed: int = 6
    mu_max: float = 0.8
    table_margin: float = 0.002
    shadows: bool = True
    shadow_step: float = 0.005
    thin_silhouettes: bool = True
    nms_translation: float = 0.03
    max_grasps: int = 100
    nms_rotation: float = np.deg2rad(30.0)
    seed: int = 0


# ============================================================================ cloud helpers


def find_table_plane(
    points: np.ndarray,
    distance: float,
    clearance: float,
    iterations: int = 120,
    seed: int = 0,
    hint: tuple[np.ndarray, float] | None = None,
    max_behind: float = 0.03,
    min_inliers: float = 0.1,
) -> tuple[np.ndarray, float] | None:
    """The table plane ``(n, d)`` (``n·p + d = 0``, camera side positive) or ``None``.

    Uses :func:`collector.scene.fit_table_plane` (seeded RANSAC among planes facing the
    camera, least-squares refined). A plane is accepted only when at least ``min_inliers``
    of the points lie on it and at most ``max_behind`` of them lie more than
    ``2·clearance`` behind it (a table has nothing under it; an object's top face does);
    otherwise its inliers are removed and the search repeats (3 planes at most).
    ``hint`` (e.g. from ``T_base_camera``) is refined on its inliers instead; a hint that
    fewer than ``min_inliers`` of the points support (a wrong camera pose) is ignored.
    """
    from collector.scene import CloudError, fit_table_plane

    n_pts = len(points)
    if n_pts < 50:
        return None
    if hint is not None:
        hn = np.asarray(hint[0], float)
        hn = hn / np.linalg.norm(hn)
        hd = float(hint[1])
        if hd < 0:
            hn, hd = -hn, -hd
        inl = np.abs(points @ hn + hd) < max(3 * distance, 0.01)
        if inl.sum() >= max(30, min_inliers * n_pts):
            pl = fit_table_plane(points[inl], distance=distance, iterations=iterations,
                                 seed=seed, max_tilt_deg=89.0)
            n, d = pl[:3], float(pl[3])
            return (n, d) if n @ hn >= 0.98 else (hn, hd)  # refined unless it wandered off
        log.info("table hint has too few inliers (%d); fitting the table instead", inl.sum())
    remaining = points
    for _ in range(3):
        if len(remaining) < 50:
            return None
        try:
            pl = fit_table_plane(remaining, distance=distance, iterations=iterations, seed=seed)
        except CloudError:
            return None
        n, d = pl[:3], float(pl[3])
        inl = np.abs(remaining @ n + d) <= distance
        behind = np.mean(points @ n + d < -2 * clearance)
        if inl.sum() >= min_inliers * n_pts and behind <= max_behind:
            return n, d
        remaining = remaining[~inl]
    return None


def occlusion_shadows(
    points: np.ndarray,
    normals: np.ndarray,
    object_mask: np.ndarray,
    plane: tuple[np.ndarray, float] | None,
    voxel: float,
    step: float,
    max_length: float = 0.15,
    jump: float = 0.01,
    smooth_contact_depth: float = 0.01,
    fine_depth: float = 0.015,
    table_silhouettes: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points on the surface of the camera's shadow behind each object's silhouette.

    A single depth view says nothing about the space behind a visible surface, so the
    detector treats the object as filling it (the single-view visual hull). Object points
    on an occluding contour — in the image (``u = x/z, v = y/z``) their same-surface
    neighbours (``|Δz| < jump``) within ``ρ = 2.5·voxel/z̄`` are off-centre by more than
    ``0.25 ρ`` — are extruded along their view ray ``r = p/|p|`` in ``step``s down to the
    table (or ``max_length``). Each shadow point gets the contour's outward normal: the
    offset ``p − mean(neighbours)`` with its component along ``r`` removed (at an
    occluding contour of a smooth surface the true normal is perpendicular to the ray),
    averaged over the contour points within ``2·voxel``. Behind a *smooth* contour (the
    visible normal there is within 45° of perpendicular to the ray, e.g. a sphere) the hidden
    surface curves away, so only shadow points within ``smooth_contact_depth`` of it keep
    a normal; deeper ones (zero normal) still block the fingers but are never contacts.
    Behind a crease (a box's or a can's top edge) the hidden wall is taken as straight.
    At a corner of the contour (the resultant length of the neighbouring contour directions
    is below 0.95) no direction is the surface normal: those shadows are never contacts.
    ``table_silhouettes``: a camera-facing point (normal within 30° of the ray) that is
    off-centre among its *object* neighbours is on the silhouette too (the table is never
    the object's surface), which finds the edges of objects thinner than ``jump``; those
    thin silhouettes get extra half steps within ``fine_depth`` (a 10 mm wall gets several
    shadow samples instead of one).
    Returns ``(shadow points (M, 3), shadow normals (M, 3), contour point indices)``.
    """
    obj_idx = np.flatnonzero(object_mask)
    empty = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64)
    if len(obj_idx) < 10:
        return empty
    z = np.maximum(points[:, 2], 1e-3)
    uv = points[:, :2] / z[:, None]
    rho = 2.5 * voxel / float(np.median(z[obj_idx]))
    tree = cKDTree(uv)
    k = min(64, len(points))
    _, nb = tree.query(uv[obj_idx], k=k, distance_upper_bound=rho)
    nb = np.asarray(nb).reshape(len(obj_idx), k)
    have = nb < len(points)
    nbc = np.where(have, nb, 0)
    d_z = np.abs(points[nbc, 2] - points[obj_idx, 2][:, None]) < jump
    pca = estimate_normals(points[obj_idx], 3.0 * voxel, 20)  # image normals fail at contours
    ray_o = points[obj_idx] / np.linalg.norm(points[obj_idx], axis=1, keepdims=True)
    facing = np.abs(np.sum(pca * ray_o, axis=1)) >= np.cos(np.pi / 6)

    def off_centre(same: np.ndarray) -> np.ndarray:
        cnt = np.maximum(same.sum(axis=1), 1)
        mean_uv = np.einsum("nk,nkd->nd", same, uv[nbc]) / cnt[:, None]
        return np.linalg.norm(uv[obj_idx] - mean_uv, axis=1) > 0.25 * rho

    # (1) a depth jump of more than ``jump`` to the neighbours; (2) ``table_silhouettes``:
    # the table is never the object's surface, so a camera-facing object point (normal
    # within 30° of the ray) off-centre among its *object* neighbours is on the silhouette
    # even when the object is thinner than ``jump`` (a plate, a wrench); the foot of a
    # visible side wall (not facing the camera) is not.
    same = have & d_z
    contour = off_centre(same)
    thin = np.zeros(len(obj_idx), bool)
    if table_silhouettes:
        same_obj = same & object_mask[nbc]
        thin = off_centre(same_obj) & facing & ~contour
        contour |= thin
        same = np.where(thin[:, None], same_obj, same)
    cnt = np.maximum(same.sum(axis=1), 1)
    if not contour.any():
        return empty
    src = obj_idx[contour]
    mean3 = np.einsum("nk,nkd->nd", same[contour], points[nbc[contour]]) / cnt[contour, None]
    p = points[src]
    ray = p / np.linalg.norm(p, axis=1, keepdims=True)
    out = p - mean3
    out -= np.sum(out * ray, axis=1, keepdims=True) * ray
    norm = np.linalg.norm(out, axis=1)
    good = norm > 1e-6
    p, ray, out = p[good], ray[good], out[good] / norm[good, None]
    pca_src = pca[contour][good]
    thin = thin[contour][good]
    smooth = np.abs(np.sum(pca_src * ray, axis=1)) < np.cos(np.pi / 4)
    src = src[good]
    if len(p) >= 3:  # smooth the contour directions along the contour (within 2 voxels)
        _, cn = cKDTree(p).query(p, k=min(9, len(p)), distance_upper_bound=2.0 * voxel)
        cn = np.asarray(cn).reshape(len(p), -1)
        ok_n = cn < len(p)
        summed = np.einsum("nk,nkd->nd", ok_n, out[np.where(ok_n, cn, 0)])
        # resultant length of the neighbours' unit directions: ≈ 1 along a straight or
        # gently curved contour, lower at a corner, where no direction is the normal
        straight = np.linalg.norm(summed, axis=1) / np.maximum(ok_n.sum(axis=1), 1) >= 0.95
        out = summed - np.sum(summed * ray, axis=1, keepdims=True) * ray
        out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
    else:
        straight = np.ones(len(p), bool)
    # steps of ``step``, plus half steps within ``fine_depth`` behind a thin object's
    # silhouette (rule 2: its side wall, lower than ``jump``, gets several samples)
    n_steps = int(np.ceil(max_length / step))
    coarse = np.arange(1, n_steps + 1) * step
    half = np.arange(0.5, fine_depth / step, 1.0) * step
    ks = np.concatenate([coarse, half])
    sh = p[:, None, :] + ks[None, :, None] * ray[:, None, :]  # (C, n_steps, 3)
    keep = np.ones(sh.shape[:2], bool)
    keep[:, len(coarse):] = (thin & straight & ~smooth)[:, None]
    if plane is not None:
        keep &= sh @ plane[0] + plane[1] > 0.0
    nrm = np.broadcast_to(out[:, None, :], sh.shape).copy()
    nrm[smooth[:, None] & (ks[None, :] > smooth_contact_depth + 1e-9)] = 0.0
    nrm[~straight] = 0.0
    return sh[keep], nrm[keep], src


# ============================================================================ hand search


def _masked_min(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.where(mask, values, np.inf).min(axis=-1)


def _masked_max(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    return np.where(mask, values, -np.inf).max(axis=-1)


@dataclass
class _HandResult:
    """Per-candidate results of :func:`evaluate_hands` (leading shape = candidate shape)."""

    valid: np.ndarray
    mu: np.ndarray
    x_top: np.ndarray
    tips: np.ndarray
    y_centre: np.ndarray
    width: np.ndarray
    contact_left: np.ndarray  # index into the K neighbours
    contact_right: np.ndarray

    def reshape(self, *shape: int) -> _HandResult:
        return _HandResult(**{k: np.reshape(v, shape) for k, v in self.__dict__.items()})


def evaluate_hands(
    x: np.ndarray,
    y: np.ndarray,
    ny: np.ndarray,
    slab: np.ndarray,
    y0: np.ndarray | float,
    cfg: DetectorConfig,
    tip_cap: np.ndarray | float = np.inf,
) -> _HandResult:
    """Hand search for one finger placement ``y₀`` on any leading shape ``(..., K)``.

    ``x, y``: neighbour points in each candidate's local frame (origin at the seed, axes
    approach/closing); ``ny``: their normals' closing components; ``slab``: which of the K
    slots hold a real point with ``|z| < height/2`` (inside the hand's thickness).
    ``tip_cap``: the deepest tip position the table allows (per candidate); ``y₀`` a scalar
    or one offset per candidate (:func:`centred_placement`).
    Implements steps 6–8 of the module docstring; one :class:`_HandResult` per candidate.
    """
    W, f, L = cfg.max_width, cfg.finger_width, cfg.finger_length
    y0 = np.asarray(y0, dtype=y.dtype)
    yy = y - y0[..., None]
    ayy = np.abs(yy)
    palm_band = slab & (ayy < W / 2 + f)
    finger_band = palm_band & (ayy > W / 2)
    closing = slab & (ayy < W / 2)
    s_star = np.minimum(_masked_min(x, finger_band), _masked_min(x, palm_band) + L) - 1e-3
    x_top = _masked_min(x, closing)
    tips = np.minimum(np.minimum(s_star, x_top + cfg.max_depth), tip_cap)
    depth = tips - x_top
    between = closing & (x < tips[..., None])  # everything between the fingers
    enclosed = between & (x < tips[..., None] - cfg.tip_margin)  # contact candidates
    n_enc = enclosed.sum(axis=-1)
    y_max = _masked_max(yy, between)
    y_min = _masked_min(yy, between)
    with np.errstate(invalid="ignore"):
        span = y_max - y_min
        # clearance width_margin per side, down to min_width_margin when the aperture is short
        width = np.minimum(span + 2 * cfg.width_margin, W)
        fits = span + 2 * cfg.min_width_margin <= W
    valid = (
        np.isfinite(x_top)
        & (depth >= cfg.min_depth - 1e-9)
        & (n_enc >= cfg.min_enclosed)
        & fits
        & (width >= cfg.min_width)
    )
    band = cfg.contact_band
    right = enclosed & (yy > (y_max - band)[..., None])
    left = enclosed & (yy < (y_min + band)[..., None])
    cos_r = np.where(right, ny, -np.inf)
    cos_l = np.where(left, -ny, -np.inf)
    # among the patch, prefer mid-depth points (edges make poor contacts): key = cos − |x − x_mid|
    off_mid = np.abs(x - ((x_top + tips) / 2)[..., None]) * cfg.mid_depth_weight
    ir = np.argmax(cos_r - off_mid, axis=-1)
    il = np.argmax(cos_l - off_mid, axis=-1)
    cr = np.take_along_axis(cos_r, ir[..., None], -1)[..., 0]
    cl = np.take_along_axis(cos_l, il[..., None], -1)[..., 0]
    c = np.clip(np.minimum(cr, cl), -1.0, 1.0)
    valid &= c > 1e-3
    with np.errstate(invalid="ignore", divide="ignore"):
        mu = np.sqrt(np.maximum(1.0 - c * c, 0.0)) / np.maximum(c, 1e-3)
    valid &= mu <= cfg.mu_max
    with np.errstate(invalid="ignore"):
        y_centre = np.where(valid, y0 + (y_max + y_min) / 2, 0.0)
    return _HandResult(
        valid=valid,
        mu=np.where(valid, mu, np.inf),
        x_top=x_top,
        tips=tips,
        y_centre=y_centre,
        width=width,
        contact_left=il,
        contact_right=ir,
    )


def centred_placement(
    x: np.ndarray, y: np.ndarray, slab: np.ndarray, cfg: DetectorConfig
) -> np.ndarray:
    """The finger placement ``y₀`` that centres the open hand on the object (per candidate).

    Among the slab points within the hand's reach (``|y| < W/2 + f + max|placement|``) and
    within ``max_depth`` of the first surface ``x_top``, ``y₀ = (y_max + y_min)/2``
    (clipped to ``±W/2``; 0 where there are none). Fixed placements leave only a few mm of
    slack for an object almost as wide as the aperture (a 80 mm plate in a 100 mm hand);
    this one straddles it whenever it fits.
    """
    reach = cfg.max_width / 2 + cfg.finger_width + max(map(abs, cfg.placements), default=0.0)
    band = slab & (np.abs(y) < reach)
    x_t = _masked_min(x, band)
    near = band & (x < (x_t + cfg.max_depth)[..., None])
    with np.errstate(invalid="ignore"):
        mid = (_masked_max(y, near) + _masked_min(y, near)) / 2
    mid = np.where(np.isfinite(mid), mid, 0.0)
    return np.clip(mid, -cfg.max_width / 2, cfg.max_width / 2).astype(y.dtype)


def _table_clearance(
    plane: tuple[np.ndarray, float],
    centre: np.ndarray,
    rot: np.ndarray,
    width: np.ndarray,
    depth: np.ndarray,
    cfg: DetectorConfig,
) -> np.ndarray:
    """Smallest signed table distance over the gripper's boxes (fingers, palm, hand housing).

    For a box with centre ``c`` and half extents ``e`` in the grasp frame, the lowest vertex
    along the table normal ``n`` is at ``n·(t + R c) + d − Σ_k e_k |n·R_k|``.
    """
    n, d = plane
    proj = np.einsum("nij,i->nj", rot, n)  # n · (x, y, z) axes, (N, 3)
    base = centre @ n + d
    L, f, h, p = cfg.finger_length, cfg.finger_width, cfg.height, cfg.palm_thickness
    x_back = depth - L - p
    boxes = [  # (centre x, half extents) — fingers+palm as one slab, hand housing, flange
        ((depth + x_back) / 2, (depth - x_back) / 2, width / 2 + f, np.full_like(width, h / 2)),
        (x_back - 0.0325, np.full_like(width, 0.0325), np.full_like(width, 0.10),
         np.full_like(width, 0.03)),
    ]
    out = np.full(len(width), np.inf)
    for cx, ex, ey, ez in boxes:
        low = base + cx * proj[:, 0] - ex * np.abs(proj[:, 0]) - ey * np.abs(proj[:, 1])
        low -= ez * np.abs(proj[:, 2])
        out = np.minimum(out, low)
    return out


def boxes_collide(
    points_tree: cKDTree,
    points: np.ndarray,
    rot: np.ndarray,
    centre: np.ndarray,
    width: np.ndarray,
    depth: np.ndarray,
    cfg: DetectorConfig,
    corridor: float = 0.05,
) -> np.ndarray:
    """Whether any cloud point lies inside a grasp's fingers, palm or approach corridor.

    Boxes as :func:`grippers.rigid_collision_boxes`, plus a ``corridor``-long column of the
    palm's cross-section behind the palm (GraspNet's ``approach_dist``).
    """
    hit = np.zeros(len(width), bool)
    if len(points) == 0:
        return hit
    reach = np.sqrt(
        (width / 2 + cfg.finger_width) ** 2
        + np.maximum(np.abs(depth), cfg.finger_length + cfg.palm_thickness + corridor) ** 2
        + (cfg.height / 2) ** 2
    )
    groups = points_tree.query_ball_point(centre, reach + 1e-3)
    L, f, h2 = cfg.finger_length, cfg.finger_width, cfg.height / 2
    for i, idx in enumerate(groups):
        if not idx:
            continue
        q = (points[idx] - centre[i]) @ rot[i]
        xq, yq, zq = q[:, 0], np.abs(q[:, 1]), np.abs(q[:, 2])
        w2 = width[i] / 2
        in_z = zq < h2
        fingers = (xq > depth[i] - L) & (xq < depth[i]) & (yq > w2) & (yq < w2 + f)
        back = (xq <= depth[i] - L) & (xq > depth[i] - L - cfg.palm_thickness - corridor)
        back &= yq < w2 + f
        hit[i] = bool(np.any(in_z & (fingers | back)))
    return hit


# ============================================================================ detector


class AntipodalDetector:
    """The built-in proposer. ``get_grasp`` mirrors AnyGrasp's SDK call (see module docstring)."""

    name = "builtin"

    def __init__(self, config: DetectorConfig | None = None, **overrides) -> None:
        cfg = config or DetectorConfig()
        self.config = replace(cfg, **overrides) if overrides else cfg
        self.last_reason: str | None = None

    # -------------------------------------------------------------- public call
    def get_grasp(
        self,
        points: np.ndarray,
        colors: np.ndarray | None = None,
        lims: list[float] | tuple[float, ...] | None = None,
        apply_object_mask: bool = True,
        dense_grasp: bool = False,
        collision_detection: bool = True,
        table_plane: tuple[np.ndarray, float] | np.ndarray | None = None,
        normals: np.ndarray | None = None,
        vectorized: bool = True,
    ) -> tuple[GraspGroup, ProcessedCloud]:
        """Detect grasps on a camera-frame cloud. Returns ``(GraspGroup, ProcessedCloud)``.

        ``points`` (N, 3) metres; ``colors`` (N, 3) in [0, 1] (or 0–255) or None;
        ``lims`` = [xmin, xmax, ymin, ymax, zmin, zmax] crops the cloud and the grasp
        centres; ``apply_object_mask`` seeds only on points off the table;
        ``dense_grasp`` samples ``dense_factor``× more seeds; ``collision_detection``
        runs the final box-vs-cloud check; ``table_plane`` = (n, d) or (a, b, c, d) is a
        known table plane (refined on its inliers) instead of RANSAC; ``normals`` (N, 3)
        are used instead of estimating them (e.g. :func:`collector.scene.frame_to_cloud`'s).
        ``vectorized=False`` runs the same hand search one candidate at a time (reference
        implementation for the benchmark; identical results).
        """
        self.last_reason = None
        cfg = self.config
        rng = np.random.default_rng(cfg.seed)
        if table_plane is not None and len(table_plane) == 4:
            table_plane = (np.asarray(table_plane[:3], float), float(table_plane[3]))
        pts, cols = self._validate(points, colors)
        nrm_all = None
        if normals is not None:
            nrm_all = np.asarray(normals, dtype=np.float64)
            if nrm_all.shape != pts.shape:
                raise ValueError(f"normals: expected shape {pts.shape}, got {nrm_all.shape}")
            nrm_all = np.nan_to_num(nrm_all)
        lims_a = self._validate_lims(lims)
        if len(pts) == 0:
            return self._empty("empty point cloud")
        finite = np.all(np.isfinite(pts), axis=1)
        if not finite.any():
            return self._empty(f"all {len(pts)} points are NaN or inf")
        if not finite.all():
            log.debug("dropping %d non-finite points", int((~finite).sum()))
        pts, cols = pts[finite], cols[finite]
        inside = np.all((pts >= lims_a[0::2]) & (pts <= lims_a[1::2]), axis=1)
        if not inside.any():
            return self._empty(f"all {len(pts)} points are outside lims {lims_a.tolist()}")
        pts, cols = pts[inside], cols[inside]
        nrm_in = None if normals is None else nrm_all[finite][inside]
        if cfg.voxel_size > 0:
            extra = (cols,) if nrm_in is None else (cols, nrm_in)
            out = voxel_downsample(pts, cfg.voxel_size, *extra)
            pts, cols = out[0], out[1]
            nrm_in = out[2] if nrm_in is not None else None
        if len(pts) < 20:
            return self._empty(f"only {len(pts)} points after voxelising: too few")
        plane = find_table_plane(
            pts, cfg.table_distance, cfg.table_clearance, cfg.table_iterations, cfg.seed,
            table_plane,
        )
        if plane is not None:
            obj = pts @ plane[0] + plane[1] > cfg.table_clearance
        else:
            obj = np.ones(len(pts), bool)
        if nrm_in is not None:
            lens = np.linalg.norm(nrm_in, axis=1, keepdims=True)
            nrm = np.where(lens > 1e-9, nrm_in / np.maximum(lens, 1e-9), 0.0)
        else:
            nrm = np.zeros_like(pts)
            if obj.sum() >= 3:  # normals only where grasps can touch: off the table
                nrm[obj] = estimate_normals(pts[obj], cfg.normal_radius, cfg.normal_max_nn)
        if plane is not None:
            nrm[~obj] = plane[0]
        normals = nrm
        cloud = ProcessedCloud(
            pts.astype(np.float32), cols.astype(np.float32), normals.astype(np.float32), obj, plane
        )
        seed_mask = obj if apply_object_mask else np.ones(len(pts), bool)
        if seed_mask.sum() < cfg.min_enclosed * 2:
            return self._empty("no object left after table removal", cloud)
        n_vis = len(pts)
        if cfg.shadows:
            sh_p, sh_n, contour = occlusion_shadows(
                pts, normals, obj, plane, cfg.voxel_size, cfg.shadow_step,
                table_silhouettes=cfg.thin_silhouettes,
            )
            # an occluding contour is an edge: its own normal is no contact normal (its
            # shadow carries the contact); a zero normal never passes the friction test
            normals[contour] = 0.0
            pts = np.vstack([pts, sh_p])
            normals = np.vstack([normals, sh_n])
            obj = np.concatenate([obj, np.ones(len(sh_p), bool)])
            seed_mask = np.concatenate([seed_mask, np.zeros(len(sh_p), bool)])
        gg = self._search(pts, normals, seed_mask, obj, plane, rng, dense_grasp, vectorized)
        if len(gg):
            gg.extras["shadow_contacts"] = gg.extras.pop("contact_ids") >= n_vis
        if len(gg):
            t = gg.translations
            keep = np.all((t >= lims_a[0::2]) & (t <= lims_a[1::2]), axis=1)
            gg = gg[np.flatnonzero(keep)]
        if len(gg) == 0:
            self.last_reason = "no antipodal, collision-free grasp found"
            log.info("builtin proposer: %s", self.last_reason)
            return gg, cloud
        gg.sort_by_score()
        if collision_detection:
            gg = self._nms_collision_free(gg, pts[obj])
        else:
            gg = gg.nms(cfg.nms_translation, cfg.nms_rotation)[0 : cfg.max_grasps]
        if len(gg) == 0:
            self.last_reason = "no antipodal, collision-free grasp found"
            log.info("builtin proposer: %s", self.last_reason)
        return gg, cloud

    def _nms_collision_free(self, gg: GraspGroup, scene: np.ndarray) -> GraspGroup:
        """Greedy NMS over the collision-free grasps, checking collisions lazily.

        Visiting grasps by descending score, a grasp suppressed by an already kept one is
        skipped; otherwise it is kept if :func:`boxes_collide` finds no scene point in its
        boxes. This equals "drop colliding grasps, then NMS" (colliding grasps are never
        kept, so they suppress nothing) but checks only the grasps NMS would keep.
        At most ``max_grasps`` are kept.
        """
        cfg = self.config
        tree = cKDTree(scene) if len(scene) else None
        R, t = gg.rotation_matrices, gg.translations
        r_flat = R.reshape(-1, 9)
        widths, depths = gg.widths, gg.depths
        cos_thresh = np.cos(cfg.nms_rotation)
        kept: list[int] = []
        for i in range(len(gg)):
            if kept:
                k = np.asarray(kept)
                close = np.linalg.norm(t[k] - t[i], axis=1) < cfg.nms_translation
                close &= (r_flat[k] @ r_flat[i] - 1.0) / 2.0 > cos_thresh
                if close.any():
                    continue
            if tree is not None and boxes_collide(
                tree, scene, R[i : i + 1], t[i : i + 1], widths[i : i + 1], depths[i : i + 1], cfg
            )[0]:
                continue
            kept.append(i)
            if len(kept) >= cfg.max_grasps:
                break
        return gg[np.asarray(kept, dtype=np.int64)]

    # -------------------------------------------------------------- helpers
    def _empty(self, reason: str, cloud: ProcessedCloud | None = None):
        self.last_reason = reason
        log.warning("builtin proposer: %s; returning no grasps", reason)
        return GraspGroup(), cloud if cloud is not None else ProcessedCloud.empty()

    @staticmethod
    def _validate(points, colors) -> tuple[np.ndarray, np.ndarray]:
        try:
            pts = np.asarray(points, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"points: not a numeric array ({exc})") from None
        if pts.size == 0:
            return np.zeros((0, 3)), np.zeros((0, 3))
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points: expected shape (N, 3), got {pts.shape}")
        if colors is None:
            cols = np.zeros_like(pts)
        else:
            cols = np.asarray(colors, dtype=np.float64)
            if cols.shape != pts.shape:
                raise ValueError(f"colors: expected shape {pts.shape}, got {cols.shape}")
            if cols.size and np.nanmax(cols) > 1.0:
                cols = cols / 255.0
            cols = np.nan_to_num(cols)
        return pts, cols

    @staticmethod
    def _validate_lims(lims) -> np.ndarray:
        if lims is None:
            return np.asarray(NO_CROP_LIMS, float)
        arr = np.asarray(lims, dtype=float).reshape(-1)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise ValueError("lims: expected 6 finite numbers [xmin, xmax, ymin, ymax, zmin, zmax]")
        if np.any(arr[0::2] > arr[1::2]):
            raise ValueError(f"lims: each min must be <= its max, got {arr.tolist()}")
        return arr

    def _frames(self, pts, normals, seed_idx):
        """Seed frames from the normal covariance: (S, P, 3) normals and z axes, ok mask.

        The P = ``num_spins`` z axes are the curvature axis turned about the normal by
        k·π/P (k = 0 … P−1): k = 0 is GPD's frame, the others cover flat patches.
        """
        cfg = self.config
        tree = cKDTree(pts)
        k = min(cfg.frame_neighbours, len(pts))
        _, nb = tree.query(pts[seed_idx], k=k, distance_upper_bound=cfg.frame_radius)
        nb = np.asarray(nb).reshape(len(seed_idx), k)
        valid = nb < len(pts)
        npad = np.vstack([normals, np.zeros((1, 3))])
        nn = npad[np.where(valid, nb, len(pts))]
        cov = np.einsum("ski,skj->sij", nn, nn)
        _, vec = np.linalg.eigh(cov)
        normal = vec[:, :, 2]
        axis = vec[:, :, 0]
        flip = np.sum(normal * normals[seed_idx], axis=1) < 0
        normal[flip] *= -1
        binormal = np.cross(axis, normal)
        ok = valid.sum(axis=1) >= 5
        phi = np.arange(cfg.num_spins) * (np.pi / cfg.num_spins)
        z2 = np.cos(phi)[None, :, None] * axis[:, None] + np.sin(phi)[None, :, None] * binormal[:, None]
        n2 = np.broadcast_to(normal[:, None], z2.shape).copy()
        return n2, z2, ok

    def _search(self, pts, normals, seed_mask, scene_mask, plane, rng, dense, vectorized):
        cfg = self.config
        cand_idx = np.flatnonzero(seed_mask)
        # one seed per seed_spacing cell, then a seeded random subset
        cells = np.floor(pts[cand_idx] / cfg.seed_spacing).astype(np.int64)
        _, first = np.unique(cells, axis=0, return_index=True)
        pool = cand_idx[np.sort(first)]
        n_seeds = cfg.num_seeds * (cfg.dense_factor if dense else 1)
        seed_idx = np.sort(rng.choice(pool, size=min(n_seeds, len(pool)), replace=False))
        n2, z2, ok = self._frames(pts, normals, seed_idx)
        seed_idx, n2, z2 = seed_idx[ok], n2[ok], z2[ok]
        if len(seed_idx) == 0:
            return GraspGroup()
        # candidate frames (S, G, 3): approach x, closing y, thickness z
        thetas = np.linspace(-cfg.rotation_range, cfg.rotation_range, cfg.num_rotations)
        ct, st = np.cos(thetas), np.sin(thetas)
        b2 = np.cross(z2, n2)
        ax = -(ct[None, None, :, None] * n2[:, :, None] + st[None, None, :, None] * b2[:, :, None])
        zz = np.broadcast_to(z2[:, :, None], ax.shape)
        S = len(seed_idx)
        ax = ax.reshape(S, -1, 3)
        zz = zz.reshape(S, -1, 3).copy()
        yy = np.cross(zz, ax)
        origin = pts[seed_idx]
        view = origin / np.linalg.norm(origin, axis=1, keepdims=True)
        ok_c = np.einsum("sgd,sd->sg", ax, view) >= np.cos(cfg.max_view_angle)
        tip_cap = np.full(ok_c.shape, np.inf)
        if plane is not None:
            ok_c &= ax @ plane[0] <= 0.2  # never approach from under the table
            tip_cap = self._table_tip_cap(plane, origin, ax, yy, zz)
        # neighbourhoods in the scene without the table (the table is checked analytically)
        scene_idx = np.flatnonzero(scene_mask)
        scene_pts = pts[scene_idx]
        tree = cKDTree(scene_pts)
        k = min(cfg.hand_neighbours, len(scene_pts))
        _, nb = tree.query(origin, k=k, distance_upper_bound=cfg.hand_radius)
        nb = np.asarray(nb).reshape(S, k)
        valid_pt = nb < len(scene_pts)
        nb_c = np.where(valid_pt, nb, 0)
        rel = (scene_pts[nb_c] - origin[:, None]).astype(np.float32)  # (S, K, 3)
        nrm = normals[scene_idx][nb_c].astype(np.float32)
        # The thickness axis z is shared by the num_rotations frames of one spin: compact each
        # (seed, spin)'s neighbours to those inside the hand's slab |z| < h/2 once.
        P, R = z2.shape[1], cfg.num_rotations
        zc = np.matmul(rel, z2.transpose(0, 2, 1).astype(np.float32))  # (S, K, P)
        in_slab = valid_pt[:, :, None] & (np.abs(zc) < cfg.height / 2)
        in_slab = in_slab.transpose(0, 2, 1)  # (S, P, K)
        k2 = int(min(max(in_slab.sum(axis=-1).max(), 1), cfg.slab_neighbours))
        order = np.argsort(~in_slab, axis=-1, kind="stable")[..., :k2]  # slab points first
        slab = np.take_along_axis(in_slab, order, -1)  # (S, P, k2)
        rel_c = rel[np.arange(S)[:, None, None], order]  # (S, P, k2, 3)
        nrm_c = nrm[np.arange(S)[:, None, None], order]
        frames = np.stack([ax, yy, zz], axis=-1).astype(np.float32).reshape(S, P, R, 3, 3)
        if vectorized:
            xy = np.matmul(rel_c[:, :, None], frames[..., :2])  # (S, P, R, k2, 2)
            ny = np.matmul(nrm_c[:, :, None], frames[..., 1:2])[..., 0]  # (S, P, R, k2)
            sl = np.broadcast_to(slab[:, :, None], ny.shape)
            y0s: list = list(cfg.placements)
            if cfg.centre_placement:
                y0s.append(centred_placement(xy[..., 0], xy[..., 1], sl, cfg))
            results = [
                evaluate_hands(
                    xy[..., 0], xy[..., 1], ny, sl, y0, cfg, tip_cap.reshape(S, P, R)
                ).reshape(S, P * R)
                for y0 in y0s
            ]
        else:
            results = self._search_loop(rel_c, nrm_c, slab, frames, tip_cap.reshape(S, P, R))
        nb_c = np.take_along_axis(
            np.broadcast_to(nb_c[:, None], (S, P, nb_c.shape[1])), order, -1
        )  # neighbour ids in compacted order
        # keep the best placement per candidate (lowest μ)
        mus = np.stack([r.mu for r in results])
        pick = np.argmin(mus, axis=0)
        sel = lambda name: np.take_along_axis(  # noqa: E731
            np.stack([getattr(r, name) for r in results]), pick[None], 0
        )[0]
        best = _HandResult(
            valid=sel("valid") & ok_c,
            mu=sel("mu"),
            x_top=sel("x_top"),
            tips=sel("tips"),
            y_centre=sel("y_centre"),
            width=sel("width"),
            contact_left=sel("contact_left"),
            contact_right=sel("contact_right"),
        )
        si, gi = np.nonzero(best.valid)
        if si.size == 0:
            return GraspGroup()
        A, Y, Z = ax[si, gi], yy[si, gi], zz[si, gi]
        x_top = best.x_top[si, gi]
        centre = origin[si] + x_top[:, None] * A + best.y_centre[si, gi][:, None] * Y
        depth = best.tips[si, gi] - x_top
        width = np.minimum(best.width[si, gi].astype(np.float64), cfg.max_width)  # f32 → ≤ W
        rot = np.stack([A, Y, Z], axis=-1)
        mu = best.mu[si, gi]
        if plane is not None:
            clear = _table_clearance(plane, centre, rot, width, depth, cfg)
            keep = clear >= cfg.table_margin
        else:
            keep = np.ones(len(si), bool)
        pi = gi // R
        cid = np.stack(
            [nb_c[si, pi, best.contact_left[si, gi]], nb_c[si, pi, best.contact_right[si, gi]]],
            axis=1,
        )
        contacts = scene_pts[cid]
        contact_ids = scene_idx[cid]
        gg = GraspGroup.from_components(
            scores=1.1 - mu,
            widths=width,
            heights=np.full(len(si), cfg.height),
            depths=depth,
            rotations=rot,
            translations=centre,
        )
        gg.extras = {"contacts": contacts, "mu": mu, "contact_ids": contact_ids}
        return gg[np.flatnonzero(keep)]

    def _table_tip_cap(self, plane, origin, ax, yy, zz) -> np.ndarray:
        """Deepest tip position ``s`` (local x) keeping the open hand ``table_margin`` above the table.

        With ``h_o`` the seed's height and ``a_n, y_n, z_n`` the frame axes' components along
        the table normal, the finger slab's lowest point at tips ``s`` (approach downwards,
        ``a_n < 0``) is ``h_o + s·a_n − (W/2 + f + |y₀|max)|y_n| − (h/2)|z_n|``; solving for
        ``s`` gives the cap (∞ when not approaching downwards).
        """
        cfg = self.config
        n, d = plane
        h_o = origin @ n + d  # (S,)
        a_n, y_n, z_n = ax @ n, yy @ n, zz @ n
        reach = cfg.max_width / 2 + cfg.finger_width
        k = cfg.table_margin - h_o[:, None] + reach * np.abs(y_n) + cfg.height / 2 * np.abs(z_n)
        with np.errstate(divide="ignore", invalid="ignore"):
            cap = np.where(a_n < -1e-6, k / np.minimum(a_n, -1e-6), np.inf)
        return cap

    def _search_loop(self, rel_c, nrm_c, slab, frames, tip_cap) -> list[_HandResult]:
        """Reference hand search: one candidate and one placement at a time (slow, same math)."""
        cfg = self.config
        S, P, R = frames.shape[:3]
        names = ("valid", "mu", "x_top", "tips", "y_centre", "width",
                 "contact_left", "contact_right")
        out = []
        y0s: list = list(cfg.placements) + ([None] if cfg.centre_placement else [])
        for y0 in y0s:
            acc: dict[str, np.ndarray] = {}
            for s in range(S):
                for p in range(P):
                    for r in range(R):
                        fr = frames[s, p, r]
                        loc = rel_c[s, p] @ fr[:, :2]
                        ny = nrm_c[s, p] @ fr[:, 1]
                        y0_c = y0
                        if y0 is None:
                            y0_c = centred_placement(loc[:, 0], loc[:, 1], slab[s, p], cfg)
                        res = evaluate_hands(
                            loc[:, 0], loc[:, 1], ny, slab[s, p], y0_c, cfg, tip_cap[s, p, r]
                        )
                        for name in names:
                            val = np.asarray(getattr(res, name))
                            acc.setdefault(name, np.empty((S, P * R), val.dtype))[s, p * R + r] = val
            out.append(_HandResult(**acc))
        return out
