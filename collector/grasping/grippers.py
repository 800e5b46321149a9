"""Gripper meshes in the grasp frame, for drawing (viser) and collision checks.

Grasp frame (GraspNet/AnyGrasp, DESIGN §3): x = approach (from the palm towards the finger
tips), y = closing (fingers at ±width/2), z = finger thickness ("height").

**TCP (tool centre point) of both meshes = the grasp-frame origin**: the point midway
between the two fingers' inner (contact) faces, ``depth`` behind the finger tips along
−x. So a mesh drawn at a grasp's pose has its finger tips at ``x = depth``, i.e. they reach
``depth`` past the grasp centre, exactly as a graspnetAPI row describes it.

Rigid parallel-jaw (Franka-hand-like) — the same box model the built-in detector uses
for collision (:func:`rigid_collision_boxes`):

* two fingers, each ``FINGER_WIDTH`` (10 mm, along y) × ``HEIGHT`` (20 mm, along z) ×
  ``FINGER_LENGTH`` (60 mm, along x), occupying x ∈ (depth − 0.06, depth) and
  |y| ∈ (width/2, width/2 + 0.01);
* a palm bar ``PALM_THICKNESS`` (10 mm) deep behind the fingers spanning both;
* (mesh only, ``hand=True``) a Franka-hand-like housing behind the palm: 200 × 60 × 65 mm
  box (y × z × x), centred on the y axis, plus a 30 mm flange stub.

Fin-ray (compliant) gripper — two tapered fin-ray fingers ≈ 100 mm long on a palm:

* each finger is a wedge: the inner (contact) face is flat at |y| = width/2, spanning
  x ∈ (depth − 0.10, depth); the outer face tapers from ``FINRAY_BASE`` (30 mm) thick at
  the base to ``FINRAY_TIP`` (4 mm) at the tip; 25 mm along z; internal ribs drawn as thin
  slabs between the faces;
* a palm plate 15 mm deep behind the finger bases, and the same flange stub.
"""

from __future__ import annotations

import numpy as np
import trimesh

FINGER_WIDTH = 0.01  # along y (closing)
FINGER_LENGTH = 0.06  # along x (approach)
HEIGHT = 0.02  # along z (thickness)
PALM_THICKNESS = 0.01  # along x, behind the fingers
MAX_WIDTH = 0.10  # largest aperture of the rigid model, metres
DEFAULT_DEPTH = 0.02

FINRAY_LENGTH = 0.10
FINRAY_BASE = 0.03
FINRAY_TIP = 0.004
FINRAY_HEIGHT = 0.025
FINRAY_PALM = 0.015
FINRAY_WIDTH = 0.10

RIGID_COLOR = (90, 140, 220, 255)
FINRAY_COLOR = (235, 140, 40, 255)


def _box(lo: tuple[float, float, float], hi: tuple[float, float, float]) -> trimesh.Trimesh:
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(
        extents=hi_a - lo_a, transform=trimesh.transformations.translation_matrix((lo_a + hi_a) / 2)
    )


def rigid_collision_boxes(
    width: float = 0.08, depth: float = DEFAULT_DEPTH
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The rigid gripper's collision model as axis-aligned boxes ``(lo, hi)`` in the grasp frame.

    Left finger, right finger, palm (x ∈ (depth − 0.07, depth − 0.06), spanning both fingers).
    """
    w2 = width / 2
    h2 = HEIGHT / 2
    x0 = depth - FINGER_LENGTH
    return [
        (np.array([x0, -w2 - FINGER_WIDTH, -h2]), np.array([depth, -w2, h2])),
        (np.array([x0, w2, -h2]), np.array([depth, w2 + FINGER_WIDTH, h2])),
        (
            np.array([x0 - PALM_THICKNESS, -w2 - FINGER_WIDTH, -h2]),
            np.array([x0, w2 + FINGER_WIDTH, h2]),
        ),
    ]


def rigid_gripper_mesh(
    width: float = 0.08, depth: float = DEFAULT_DEPTH, hand: bool = True
) -> trimesh.Trimesh:
    """Franka-hand-like parallel-jaw gripper in the grasp frame (TCP at the origin).

    ``width``: finger opening (inner faces at ±width/2, 0 < width ≤ 0.10 m);
    ``depth``: finger tips at x = depth. ``hand=False`` gives only the collision boxes.
    """
    if not (0.0 <= width <= MAX_WIDTH + 1e-9):
        raise ValueError(f"width: must be in [0, {MAX_WIDTH}] m, got {width}")
    parts = [_box(tuple(lo), tuple(hi)) for lo, hi in rigid_collision_boxes(width, depth)]
    if hand:
        x_back = depth - FINGER_LENGTH - PALM_THICKNESS
        parts.append(_box((x_back - 0.065, -0.10, -0.03), (x_back, 0.10, 0.03)))
        parts.append(_box((x_back - 0.065 - 0.03, -0.031, -0.031), (x_back - 0.065, 0.031, 0.031)))
    mesh = trimesh.util.concatenate(parts)
    mesh.visual.face_colors = RIGID_COLOR
    return mesh


def _finray_finger(side: float, width: float, depth: float) -> list[trimesh.Trimesh]:
    """One fin-ray finger (side = +1 right / −1 left): a wedge hull plus internal ribs."""
    x_tip, x_base = depth, depth - FINRAY_LENGTH
    y_in = side * width / 2
    h2 = FINRAY_HEIGHT / 2

    def outer(x: float) -> float:
        frac = (x - x_base) / FINRAY_LENGTH
        return side * (width / 2 + FINRAY_BASE + (FINRAY_TIP - FINRAY_BASE) * frac)

    parts: list[trimesh.Trimesh] = []
    # inner contact membrane, outer membrane (thin shells), as hulls of their corner points
    shell = 0.002
    for y_face, sign in ((y_in, side), (None, -side)):
        pts = []
        for x in (x_base, x_tip):
            y = y_face if y_face is not None else outer(x)
            for dy in (0.0, sign * shell):
                for z in (-h2, h2):
                    pts.append((x, y + dy, z))
        parts.append(trimesh.convex.convex_hull(np.array(pts)))
    # ribs: slabs across the finger, inclined like a fin-ray's cross beams
    for k in range(1, 6):
        x = x_base + FINRAY_LENGTH * k / 6.5
        pts = []
        for dx in (0.0, 0.0025):
            for z in (-h2, h2):
                pts.append((x + dx, y_in, z))
                pts.append((x + dx + 0.006, outer(x + dx + 0.006), z))
        parts.append(trimesh.convex.convex_hull(np.array(pts)))
    return parts


def finray_gripper_mesh(width: float = FINRAY_WIDTH, depth: float = 0.04) -> trimesh.Trimesh:
    """Fin-ray gripper in the grasp frame (TCP at the origin, finger tips at x = depth).

    ``width`` is the opening between the flat inner faces (default the fully open 0.10 m).
    """
    if not (0.0 <= width <= 0.2):
        raise ValueError(f"width: must be in [0, 0.2] m, got {width}")
    parts: list[trimesh.Trimesh] = []
    for side in (-1.0, 1.0):
        parts.extend(_finray_finger(side, width, depth))
    x_base = depth - FINRAY_LENGTH
    half = width / 2 + FINRAY_BASE + 0.005
    parts.append(_box((x_base - FINRAY_PALM, -half, -0.02), (x_base, half, 0.02)))
    parts.append(
        _box((x_base - FINRAY_PALM - 0.03, -0.031, -0.031), (x_base - FINRAY_PALM, 0.031, 0.031))
    )
    mesh = trimesh.util.concatenate(parts)
    mesh.visual.face_colors = FINRAY_COLOR
    return mesh


def gripper_mesh_at(mesh: trimesh.Trimesh, rotation: np.ndarray, translation: np.ndarray):
    """A copy of ``mesh`` moved from the grasp frame into the parent frame: p' = R p + t."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    out = mesh.copy()
    out.apply_transform(m)
    return out
