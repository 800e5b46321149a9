"""MJCF model builder: table, objects (convex pieces), and a Fin-ray or rigid gripper.

All constants come from :mod:`collector.robot.params`. Frames (DESIGN §3): base z up,
table top at z = 0; the hand body frame is the grasp frame (x approach, y closing, z
thickness, origin = TCP). Body names used by :mod:`collector.robot.lift`: ``hand``,
``target`` (mocap), ``obj0``, ``obj1``, …; actuators ``close_l``/``close_r`` (slider
targets in metres of travel towards the centre, 0 = fully open).

Collision filtering: gripper geoms have contype 2 / conaffinity 1, objects and table
contype 1 / conaffinity 3, so the gripper touches objects and table but not itself.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from collector.geometry import Pose
from collector.robot import params as P

GRIPPERS = ("finray", "rigid")


@dataclass(frozen=True)
class SimObject:
    """One object to simulate: convex pieces in the object's mesh frame + physical data."""

    name: str
    pieces: tuple[np.ndarray, ...]  # each (V, 3) vertex array; MuJoCo takes its convex hull
    mass: float
    pose: Pose  # T_base_object
    friction: float = P.OBJECT_FRICTION
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.full(3, 1e-4))


def _fmt(a) -> str:
    return " ".join(f"{float(v):.6g}" for v in np.asarray(a).reshape(-1))


# ----------------------------------------------------------------------------- meshes


def _cache_dir() -> Path:
    root = os.environ.get("SOFTGRASP_CACHE") or os.path.join(
        os.path.expanduser("~"), ".cache", "softgrasp"
    )
    d = Path(root) / f"convex-v{P.PARAMS_VERSION}"
    d.mkdir(parents=True, exist_ok=True)
    return d


def needs_decomposition(mesh: trimesh.Trimesh, category: str | None = None) -> bool:
    """Concave enough to need a decomposition?

    Objects in :data:`params.CONVEX_CATEGORIES` use one hull. Otherwise a watertight mesh
    is decomposed when volume / hull volume < :data:`params.CONCAVITY_HULL_RATIO`; a mesh
    that is not watertight (volume undefined) in another category is decomposed.
    """
    if category in P.CONVEX_CATEGORIES:
        return False
    if mesh.is_watertight and mesh.volume > 0:
        return mesh.volume / max(mesh.convex_hull.volume, 1e-12) < P.CONCAVITY_HULL_RATIO
    return True


_PIECES: dict[str, tuple[np.ndarray, ...]] = {}


def convex_pieces(mesh: trimesh.Trimesh, category: str | None = None) -> tuple[np.ndarray, ...]:
    """Convex pieces (vertex arrays) for collision, cached in memory and on disk.

    Uses CoACD (``coacd`` on PyPI) when the mesh needs a decomposition and it is
    installed, else the single convex hull. Disk cache: ``$SOFTGRASP_CACHE`` or
    ``~/.cache/softgrasp``, keyed by the SHA-256 of vertices + faces.
    """
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    decompose = needs_decomposition(mesh, category)
    key = h.hexdigest()[:24] + ("-d" if decompose else "-h")
    if key in _PIECES:
        return _PIECES[key]
    pieces: tuple[np.ndarray, ...] | None = None
    path = _cache_dir() / f"{key}.npz"
    if path.exists():
        try:
            with np.load(path) as z:
                pieces = tuple(z[k] for k in sorted(z.files, key=lambda s: int(s[1:])))
        except (OSError, ValueError):
            pieces = None
    if pieces is None:
        pieces = _compute_pieces(mesh, decompose)
        tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
        np.savez(tmp, **{f"p{i}": p for i, p in enumerate(pieces)})
        os.replace(tmp, path)
    _PIECES[key] = pieces
    return pieces


def _compute_pieces(mesh: trimesh.Trimesh, decompose: bool) -> tuple[np.ndarray, ...]:
    if decompose:
        try:
            import coacd
        except ImportError:
            coacd = None
        if coacd is not None:
            coacd.set_log_level("error")
            parts = coacd.run_coacd(
                coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)),
                threshold=P.COACD_THRESHOLD,
                max_convex_hull=P.COACD_MAX_HULLS,
                preprocess_resolution=30,
                resolution=800,
                mcts_nodes=10,
                mcts_iterations=60,
                mcts_max_depth=2,
                max_ch_vertex=64,
                seed=0,
            )
            out = tuple(np.asarray(v, dtype=float) for v, _f in parts if len(v) >= 4)
            if out:
                return out
    hull = mesh.convex_hull
    return (np.asarray(hull.vertices, dtype=float),)


def box_inertia(extents: np.ndarray, mass: float) -> np.ndarray:
    """Principal inertia of a solid box: I_x = m (b² + c²) / 12, etc."""
    a, b, c = (float(v) for v in extents)
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def sim_object(
    name: str,
    mesh: trimesh.Trimesh,
    mass: float,
    pose: Pose,
    category: str | None = None,
    friction: float | None = None,
) -> SimObject:
    """Build a :class:`SimObject`; COM at the bounding-box centre (or the watertight centre
    of mass), inertia of the bounding box."""
    if not np.isfinite(mass) or mass <= 0:
        raise ValueError(f"mass: object {name!r} needs a positive mass, got {mass}")
    com = mesh.center_mass if mesh.is_watertight and mesh.volume > 0 else mesh.bounds.mean(axis=0)
    return SimObject(
        name=name,
        pieces=convex_pieces(mesh, category),
        mass=float(mass),
        pose=pose,
        friction=float(friction if friction is not None else P.OBJECT_FRICTION),
        com=np.asarray(com, dtype=float),
        inertia=box_inertia(mesh.extents, float(mass)),
    )


# ----------------------------------------------------------------------------- grippers


def _rigid_fingers(tip_depth: float) -> str:
    L, th, hz = P.RIGID_FINGER_LENGTH, P.RIGID_FINGER_THICKNESS, P.FINGER_HALF_Z
    x0 = tip_depth - L
    out = []
    for side, s in (("l", 1.0), ("r", -1.0)):
        y = s * (P.MAX_APERTURE / 2 + th / 2)
        out.append(
            f"""
      <body name="finger_{side}" pos="{x0:.6g} {y:.6g} 0" gravcomp="1">
        <inertial pos="{L / 2:.6g} 0 0" mass="{P.RIGID_FINGER_MASS}" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="slide_{side}" type="slide" axis="0 {-s:g} 0" range="0 {P.MAX_APERTURE / 2}"
               damping="5" armature="0.01"/>
        <geom name="pad_{side}" type="box" size="{L / 2:.6g} {th / 2:.6g} {hz:.6g}"
              pos="{L / 2:.6g} 0 0" class="grip" friction="{P.RIGID_FRICTION} {P.TORSIONAL_FRICTION} {P.ROLLING_FRICTION}"/>
      </body>"""
        )
    return "".join(out)


def _finray_fingers(tip_depth: float) -> str:
    n, L, th, hz = P.FINRAY_LINKS, P.FINRAY_LENGTH, P.FINRAY_THICKNESS, P.FINGER_HALF_Z
    ll = L / n
    x0 = tip_depth - L
    fr = f"{P.FINRAY_FRICTION} {P.TORSIONAL_FRICTION} {P.ROLLING_FRICTION}"
    out = []
    for side, s in (("l", 1.0), ("r", -1.0)):
        y = s * (P.MAX_APERTURE / 2 + th / 2)
        chain = ""
        for i in reversed(range(n)):
            hinge = (
                f'<joint name="bend_{side}{i}" type="hinge" axis="0 0 1" '
                f'range="{-P.FINRAY_RANGE} {P.FINRAY_RANGE}" stiffness="{P.FINRAY_STIFFNESS_ROOT * P.FINRAY_STIFFNESS_TAPER**i:.6g}" '
                f'damping="{P.FINRAY_DAMPING}" springref="0" armature="1e-5"/>'
            )
            chain = f"""
        <body name="link_{side}{i}" pos="{0 if i == 0 else ll:.6g} 0 0" gravcomp="1">
          <inertial pos="{ll / 2:.6g} 0 0" mass="{P.FINRAY_LINK_MASS}" diaginertia="2e-6 2e-6 2e-6"/>
          {hinge}
          <geom name="seg_{side}{i}" type="box" size="{ll / 2 - 0.0005:.6g} {th / 2:.6g} {hz:.6g}"
                pos="{ll / 2:.6g} 0 0" class="grip" friction="{fr}"/>{chain}
        </body>"""
        out.append(
            f"""
      <body name="finger_{side}" pos="{x0:.6g} {y:.6g} 0" gravcomp="1">
        <inertial pos="0 0 0" mass="0.02" diaginertia="1e-6 1e-6 1e-6"/>
        <joint name="slide_{side}" type="slide" axis="0 {-s:g} 0" range="0 {P.MAX_APERTURE / 2}"
               damping="3" armature="0.01"/>{chain}
      </body>"""
        )
    return "".join(out)


def _actuators(gripper: str) -> str:
    kp = P.RIGID_KP if gripper == "rigid" else P.FINRAY_KP
    f = P.RIGID_FORCE if gripper == "rigid" else P.FINRAY_FORCE
    return "".join(
        f'<position name="close_{s}" joint="slide_{s}" kp="{kp}" ctrlrange="0 {P.MAX_APERTURE / 2}"'
        f' forcerange="{-f} {f}"/>'
        for s in ("l", "r")
    )


# ----------------------------------------------------------------------------- model


def build_mjcf(
    objects: list[SimObject],
    gripper: str,
    hand_pose: Pose,
    table_size: tuple[float, float] = (1.0, 1.0),
    tip_depth: float = P.TIP_DEPTH,
) -> str:
    """MJCF XML of table + objects + gripper, hand and mocap target at ``hand_pose`` (base).

    ``tip_depth``: how far the finger tips reach past the TCP along +x (a grasp row's
    ``depth``; :data:`params.TIP_DEPTH` for 7-D poses)."""
    if gripper not in GRIPPERS:
        raise ValueError(f"gripper: expected one of {GRIPPERS}, got {gripper!r}")
    if not (0.0 <= tip_depth <= P.MAX_TIP_DEPTH):
        raise ValueError(f"tip_depth: must be within 0–{P.MAX_TIP_DEPTH} m, got {tip_depth}")
    assets, bodies = [], []
    for k, ob in enumerate(objects):
        geoms = []
        for j, verts in enumerate(ob.pieces):
            assets.append(f'<mesh name="m{k}_{j}" vertex="{_fmt(verts)}" maxhullvert="{P.MAX_HULL_VERTS}"/>')
            geoms.append(
                f'<geom type="mesh" mesh="m{k}_{j}" class="obj" '
                f'friction="{ob.friction} {P.TORSIONAL_FRICTION} {P.ROLLING_FRICTION}"/>'
            )
        bodies.append(
            f"""
    <body name="obj{k}" pos="{_fmt(ob.pose.xyz)}" quat="{_fmt(ob.pose.wxyz)}">
      <freejoint name="obj{k}_free"/>
      <inertial pos="{_fmt(ob.com)}" mass="{ob.mass:.6g}" diaginertia="{_fmt(ob.inertia)}"/>
      {"".join(geoms)}
    </body>"""
        )
    fingers = _rigid_fingers(tip_depth) if gripper == "rigid" else _finray_fingers(tip_depth)
    L = P.RIGID_FINGER_LENGTH if gripper == "rigid" else P.FINRAY_LENGTH
    palm_x = tip_depth - L - P.PALM_THICKNESS / 2
    palm_hy = P.MAX_APERTURE / 2 + 0.02
    hp, hq = _fmt(hand_pose.xyz), _fmt(hand_pose.wxyz)
    tx, ty = table_size[0] / 2, table_size[1] / 2
    cs = _fmt(P.CONTACT_SOLREF)
    return f"""<mujoco model="softgrasp_lift_{gripper}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{P.TIMESTEP}" integrator="{P.INTEGRATOR}" cone="{P.CONE}"
          impratio="{P.IMPRATIO}" gravity="0 0 {-P.GRAVITY}">
    <flag multiccd="{'enable' if P.MULTICCD else 'disable'}"/>
  </option>
  <default>
    <geom solref="{cs}" margin="{P.CONTACT_MARGIN}" condim="4"/>
    <default class="grip"><geom contype="2" conaffinity="1" rgba="0.2 0.45 0.8 1"/></default>
    <default class="obj"><geom contype="1" conaffinity="3" rgba="0.85 0.55 0.2 1"/></default>
  </default>
  <visual><global offwidth="640" offheight="480"/></visual>
  <asset>{"".join(assets)}</asset>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1" directional="true"/>
    <geom name="table" type="box" size="{tx:.6g} {ty:.6g} 0.02" pos="0 0 -0.02"
          contype="1" conaffinity="3" rgba="0.6 0.6 0.6 1"
          friction="{P.TABLE_FRICTION} {P.TORSIONAL_FRICTION} {P.ROLLING_FRICTION}"/>
    <body name="target" mocap="true" pos="{hp}" quat="{hq}"/>
    <body name="hand" pos="{hp}" quat="{hq}" gravcomp="1">
      <freejoint name="hand_free"/>
      <inertial pos="{palm_x:.6g} 0 0" mass="{P.HAND_MASS}" diaginertia="2e-3 2e-3 2e-3"/>
      <geom name="palm" type="box" size="{P.PALM_THICKNESS / 2:.6g} {palm_hy:.6g} {P.PALM_HALF_Z:.6g}"
            pos="{palm_x:.6g} 0 0" class="grip" rgba="0.3 0.3 0.3 1"/>{fingers}
    </body>{"".join(bodies)}
  </worldbody>
  <equality>
    <weld name="hand_weld" body1="hand" body2="target" relpose="0 0 0 1 0 0 0"
          solref="{_fmt(P.WELD_SOLREF)}"/>
  </equality>
  <actuator>{_actuators(gripper)}</actuator>
</mujoco>
"""
