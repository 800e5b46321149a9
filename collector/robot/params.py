"""Every physics constant of the simulated lift, in one place.

**These values were fixed before the paper experiment was run and are never tuned on its
result.** They were chosen from first principles (documented per block) and checked only
against the physics sanity tests in ``tests/unit/test_robot_physics.py`` (centred deep
Fin-ray grasp on a cylinder holds, a fingertip pinch on the rim of a heavy can slips, a
grasp in free air fails, rigid gripper holds a box it is centred on). Changing one of them
invalidates every stored simulated outcome: bump :data:`PARAMS_VERSION` if you do.

Frames: the hand body's frame *is* the grasp frame (GraspNet convention): x = approach,
y = closing (fingers at ±aperture/2), z = finger thickness direction; the origin is the
grasp centre (TCP). The finger tips reach :data:`TIP_DEPTH` past the TCP along +x,
as graspnetAPI's default ``depth = 0.02``.
"""

from __future__ import annotations

PARAMS_VERSION = 1

# ----------------------------------------------------------------------------- simulation
TIMESTEP = 0.004  # s; implicitfast integrator, elliptic friction cones
INTEGRATOR = "implicitfast"
CONE = "elliptic"
IMPRATIO = 5.0  # stiffer friction constraints than normal ones (less creep in a hold)
NOISE_POS = 0.001  # m, per-seed jitter (std) of the object's initial x/y position
NOISE_YAW = 0.01  # rad, per-seed jitter (std) of the object's initial yaw
GRAVITY = 9.81  # m/s²

# ----------------------------------------------------------------------------- protocol
# (DESIGN §6 / the paper): pre-grasp 15 cm back along −x, approach, close, lift 15 cm,
# hold 5 s, place back, open. Durations in simulated seconds.
PREGRASP_DISTANCE = 0.15  # m
T_SETTLE = 0.2  # object settles on the table, hand waits at the pre-grasp
T_APPROACH = 0.6  # pre-grasp → grasp, straight line (smoothstep profile)
T_CLOSE = 0.5  # fingers close
LIFT_HEIGHT = 0.15  # m, straight up in the base frame
T_LIFT = 0.8
T_HOLD = 5.0
T_PLACE = 0.8  # back down to the grasp height
T_RELEASE = 0.3  # fingers open
# Success = after the hold the object is still lifted AND has not slipped in the hand:
SUCCESS_MIN_LIFT = 0.10  # m: object's centre rose ≥ 10 cm of the 15 cm lift at hold end
SUCCESS_MAX_SLIP = 0.02  # m: object moved ≤ 2 cm in the hand frame during the hold
SUCCESS_MAX_ROT_SLIP = 0.35  # rad (≈ 20°): object rotated ≤ this in the hand during the hold

# ----------------------------------------------------------------------------- hand
# A free body with gravity compensation welded to a mocap target (NOTES "MuJoCo":
# fingers attached straight to a mocap body never lift anything).
HAND_MASS = 0.6  # kg (Franka hand ≈ 0.7 kg)
WELD_SOLREF = (0.02, 1.0)  # weld time constant 20 ms, critically damped
PALM_THICKNESS = 0.01  # m, along x, right behind the finger roots
PALM_HALF_Z = 0.02  # m
FINGER_HALF_Z = 0.012  # m: fingers are 24 mm wide along z (graspnet height 0.02 + margin)
TIP_DEPTH = 0.02  # m: finger tips at x = +TIP_DEPTH (graspnetAPI default depth) for 7-D poses
MAX_TIP_DEPTH = 0.06  # m: a grasp row's depth is honoured up to this (proposals execute as planned)
MAX_APERTURE = 0.10  # m: inner faces ±50 mm apart when open (proposer's max width 0.1)

# ----------------------------------------------------------------------------- rigid jaw
# Parallel jaw with the proposer's geometry: finger 10 mm thick (along y), 60 mm long
# (along x), aperture ≤ 100 mm; position-controlled slider per finger.
RIGID_FINGER_LENGTH = 0.06
RIGID_FINGER_THICKNESS = 0.01
RIGID_FINGER_MASS = 0.05  # kg each
RIGID_KP = 2000.0  # N/m position gain of each slider
RIGID_FORCE = 70.0  # N, force limit per finger (Franka hand: 70 N continuous)
RIGID_FRICTION = 0.9  # rubber finger pads

# ----------------------------------------------------------------------------- Fin-ray
# ≈ 100 mm finger as a chain of N links, each hinged about z (bends in the closing
# plane) with a torsional spring (stiffness k) and damping. Fingertip-only contact loads
# the compliant distal end (tip stiffness ≈ k / Σ d_j², lever d_j up to the full length):
# it bends away and slips. Deep contact loads links near the root (short lever, stiff)
# and touches several links at once, so the finger wraps and holds.
FINRAY_LINKS = 5
FINRAY_LENGTH = 0.10  # m
FINRAY_THICKNESS = 0.01  # m along y (the contact face)
FINRAY_LINK_MASS = 0.01  # kg per link
# Hinge i (0 = root) has stiffness k_i = FINRAY_STIFFNESS_ROOT · FINRAY_STIFFNESS_TAPER**i: a
# Fin-ray finger is a triangle, wide and stiff at the base, narrow and soft at the tip.
# With 4 N·m/rad and taper 0.5 (4, 2, 1, 0.5, 0.25) the tip stiffness is
# 1 / Σ_j d_j² / k_j ≈ 70 N/m, contact 3 cm from the root ≈ 3600 N/m.
FINRAY_STIFFNESS_ROOT = 4.0  # N·m/rad
FINRAY_STIFFNESS_TAPER = 0.5
FINRAY_DAMPING = 0.01  # N·m·s/rad per hinge
FINRAY_RANGE = 1.0  # rad, hinge limit either way
FINRAY_KP = 600.0  # N/m position gain of each root slider
FINRAY_FORCE = 25.0  # N, force limit per finger (soft grippers are driven gently)
FINRAY_FRICTION = 0.8  # silicone-coated finger faces

# ----------------------------------------------------------------------------- objects
OBJECT_FRICTION = 0.6  # sliding friction when the object library gives none
TABLE_FRICTION = 0.6
TORSIONAL_FRICTION = 0.005
ROLLING_FRICTION = 0.0001
CONTACT_SOLREF = (0.008, 1.0)  # contact time constant 2 × timestep, critically damped
CONTACT_MARGIN = 0.0005  # m
DEFAULT_MASS = 0.2  # kg when the object library gives none
CONVEX_CATEGORIES = ("cylindrical", "rectangular", "spherical")  # one convex hull suffices
CONCAVITY_HULL_RATIO = 0.9  # watertight mesh with volume/hull < this → decompose
COACD_THRESHOLD = 0.1  # coacd concavity threshold (coarse: collision only)
COACD_MAX_HULLS = 12
MAX_HULL_VERTS = 128  # MuJoCo maxhullvert: collision hulls simplified to ≤ 128 vertices
MULTICCD = True  # several contact points per convex pair (flat faces on flat pads hold)
