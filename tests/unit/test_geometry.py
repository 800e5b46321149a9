"""Pose geometry (DESIGN §3): validation, conversions, and algebraic properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from collector.geometry import (
    GRASP_ROW_LEN,
    Pose,
    PoseError,
    base_to_camera,
    camera_to_base,
    geodesic_angle,
    look_at,
    matrix_to_quat,
    quat_align,
    quat_canonical,
    quat_exp,
    quat_log,
    quat_mul,
    quat_slerp,
    quat_to_matrix,
    validate_pose7,
)

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
unit_quats = st.tuples(finite, finite, finite, finite).filter(
    lambda v: np.linalg.norm(v) > 0.1
).map(lambda v: np.asarray(v) / np.linalg.norm(v))
translations = st.tuples(finite, finite, finite).map(np.asarray)
poses = st.builds(Pose, unit_quats, translations)


# ---------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "bad, reason",
    [
        ([1, 0, 0, 0, 0, 0], "expected 7 numbers"),
        ([1, 0, 0, 0, 0, 0, 0, 0], "expected 7 numbers"),
        ([1.01, 0, 0, 0, 0, 0, 0], "norm"),
        ([0.5, 0, 0, 0, 0, 0, 0], "norm"),
        ([float("nan"), 0, 0, 0, 0, 0, 0], "NaN"),
        ([1, 0, 0, 0, 0, float("inf"), 0], "NaN or inf"),
        ("abc", "not a list of numbers"),
    ],
)
def test_validate_pose7_rejects_with_field_name(bad, reason):
    with pytest.raises(PoseError) as info:
        validate_pose7(bad, field="soft_pose")
    assert info.value.field == "soft_pose"
    assert "soft_pose" in str(info.value)
    assert reason in str(info.value)


def test_validate_pose7_renormalises_within_tolerance():
    out = validate_pose7([1.0005, 0, 0, 0, 0.1, 0.2, 0.3])
    assert np.linalg.norm(out[:4]) == pytest.approx(1.0, abs=1e-12)
    assert out[4:].tolist() == [0.1, 0.2, 0.3]


def test_pose_rejects_bad_translation_and_quaternion():
    with pytest.raises(PoseError, match="xyz"):
        Pose(np.array([1.0, 0, 0, 0]), np.array([0.0, np.nan, 0]))
    with pytest.raises(PoseError, match="wxyz"):
        Pose(np.array([2.0, 0, 0, 0]), np.zeros(3))
    with pytest.raises(PoseError, match="reflection"):
        Pose.from_rt(np.diag([1.0, 1.0, -1.0]), np.zeros(3))


def test_pose_is_immutable():
    p = Pose.identity()
    with pytest.raises(ValueError):
        p.xyz[0] = 1.0


# ---------------------------------------------------------------- conventions


def test_grasp_frame_columns_and_pregrasp():
    # approach = camera +z (top-down from a camera above), closing = camera +x
    R = np.stack([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]], axis=1)
    g = Pose.from_rt(R, [0.01, 0.02, 0.5])
    assert np.allclose(g.approach, [0, 0, 1])
    assert np.allclose(g.closing, [1, 0, 0])
    pre = g.pregrasp()
    assert np.allclose(pre.xyz, [0.01, 0.02, 0.35])
    assert pre.angle_to(g) == pytest.approx(0.0, abs=1e-9)


def test_grasp_row_layout_matches_graspnet():
    R = quat_to_matrix(quat_exp([0.2, -0.4, 0.9]))
    g = Pose.from_rt(R, [0.1, -0.2, 0.45])
    row = g.to_grasp_row(score=0.9, width=0.07, height=0.02, depth=0.03, object_id=4)
    assert row.shape == (GRASP_ROW_LEN,)
    assert row[0] == 0.9 and row[1] == 0.07 and row[2] == 0.02 and row[3] == 0.03
    assert np.allclose(row[4:13].reshape(3, 3), R)  # row-major
    assert np.allclose(row[13:16], [0.1, -0.2, 0.45])
    assert row[16] == 4
    assert Pose.from_grasp_row(row).isclose(g, atol=1e-9)
    with pytest.raises(PoseError, match="grasp_row"):
        Pose.from_grasp_row(row[:16])


def test_canonical_sign_and_alignment():
    q = np.array([-0.5, 0.5, 0.5, 0.5])
    assert quat_canonical(q)[0] > 0
    p = Pose(q, np.zeros(3))
    assert p.to_array7()[0] >= 0
    src = np.array([0.0, 1.0, 0.0, 0.0])
    tgt = np.array([0.0, -0.9, 0.0, np.sqrt(1 - 0.81)])
    aligned = quat_align(tgt, src)
    assert np.dot(aligned, src) > 0
    assert geodesic_angle(aligned, tgt) == pytest.approx(0.0, abs=1e-7)


def test_look_at_points_camera_z_at_target():
    T = look_at([0.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    assert np.allclose(T.rotation[:, 2], [0, 0, -1])
    # the table origin is 0.5 m in front of the lens
    p_cam = T.inverse().transform_points([[0.0, 0.0, 0.0]])[0]
    assert np.allclose(p_cam, [0, 0, 0.5])


def test_camera_base_round_trip():
    T_base_camera = look_at([0.1, -0.05, 0.45], [0.0, 0.0, 0.0])
    g_cam = Pose(quat_exp([0.1, 0.2, 0.3]), np.array([0.01, 0.0, 0.44]))
    g_base = camera_to_base(g_cam, T_base_camera)
    assert base_to_camera(g_base, T_base_camera).isclose(g_cam, atol=1e-9)


def test_offset_local_moves_along_own_axes():
    g = Pose(quat_exp([0.3, -0.2, 0.5]), np.array([0.1, 0.2, 0.3]))
    deeper = g.offset_local(dxyz=(0.03, 0, 0))
    assert np.allclose(deeper.xyz - g.xyz, 0.03 * g.approach)
    tilted = g.offset_local(rotvec=(0, np.deg2rad(10), 0))
    assert tilted.angle_to(g) == pytest.approx(np.deg2rad(10))
    assert np.allclose(tilted.closing, g.closing)  # tilt about the closing axis keeps it


# ---------------------------------------------------------------- properties


@settings(max_examples=200, deadline=None)
@given(poses)
def test_matrix_round_trip(p):
    assert Pose.from_matrix(p.as_matrix()).isclose(p, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(poses)
def test_array7_round_trip_and_q_equiv_minus_q(p):
    assert Pose.from_array7(p.to_array7()).isclose(p, atol=1e-12)
    flipped = Pose(-p.wxyz, p.xyz)
    assert flipped.isclose(p, atol=1e-9)
    assert np.allclose(flipped.rotation, p.rotation)
    assert np.allclose(flipped.to_array7(), p.to_array7())


@settings(max_examples=200, deadline=None)
@given(unit_quats)
def test_quat_matrix_round_trip(q):
    q2 = matrix_to_quat(quat_to_matrix(q))
    assert geodesic_angle(q, q2) < 1e-6


@settings(max_examples=200, deadline=None)
@given(unit_quats, unit_quats, unit_quats)
def test_geodesic_symmetry_and_triangle_inequality(a, b, c):
    ab, ba = geodesic_angle(a, b), geodesic_angle(b, a)
    assert ab == pytest.approx(ba, abs=1e-9)
    assert 0.0 <= ab <= np.pi + 1e-9
    assert geodesic_angle(a, c) <= ab + geodesic_angle(b, c) + 1e-6
    assert geodesic_angle(a, -a) == pytest.approx(0.0, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(poses, poses)
def test_composition_with_inverse_is_identity(p, q):
    ident = Pose.identity()
    assert (p @ p.inverse()).isclose(ident, atol=1e-9)
    assert (p.inverse() @ p).isclose(ident, atol=1e-9)
    # associativity with the homogeneous matrices
    assert np.allclose((p @ q).as_matrix(), p.as_matrix() @ q.as_matrix(), atol=1e-9)
    assert q.relative_to(p).isclose(p.inverse() @ q, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(unit_quats, unit_quats, st.floats(0.0, 1.0))
def test_slerp_endpoints_and_constant_speed(a, b, t):
    assert geodesic_angle(quat_slerp(a, b, 0.0), a) < 1e-6
    assert geodesic_angle(quat_slerp(a, b, 1.0), b) < 1e-5
    total = geodesic_angle(a, b)
    qt = quat_slerp(a, b, t)
    assert geodesic_angle(a, qt) == pytest.approx(t * total, abs=1e-5)


@settings(max_examples=100, deadline=None)
@given(st.tuples(finite, finite, finite).map(lambda v: np.asarray(v) * 3.0))
def test_exp_log_inverse(w):
    q = quat_exp(w)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert geodesic_angle(quat_exp(quat_log(q)), q) < 1e-6


def test_quat_mul_matches_matrix_product():
    a = quat_exp([0.3, 0.1, -0.2])
    b = quat_exp([-0.5, 0.4, 0.9])
    assert np.allclose(quat_to_matrix(quat_mul(a, b)), quat_to_matrix(a) @ quat_to_matrix(b))
