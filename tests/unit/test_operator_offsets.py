"""The operator's nudge: conventions, bounds, inversion from a gizmo pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.operator.offsets import BOUNDS, DEG, Offsets, offsets_between, offsets_from_local
from collector.geometry import Pose, quat_from_axis_angle, quat_mul


def _rigid() -> Pose:
    q = quat_mul(quat_from_axis_angle([0, 0, 1], 0.7), quat_from_axis_angle([1, 1, 0], 1.1))
    return Pose(q, np.array([0.05, -0.02, 0.6]))


def test_depth_moves_along_the_rigid_approach_axis():
    rigid = _rigid()
    soft = Offsets(depth=0.03).apply(rigid)
    assert np.allclose(soft.xyz - rigid.xyz, 0.03 * rigid.approach, atol=1e-12)
    assert soft.angle_to(rigid) < 1e-9


def test_lateral_and_height_move_along_closing_and_thickness():
    rigid = _rigid()
    soft = Offsets(lateral=0.01, height=-0.02).apply(rigid)
    expected = 0.01 * rigid.rotation[:, 1] - 0.02 * rigid.rotation[:, 2]
    assert np.allclose(soft.xyz - rigid.xyz, expected, atol=1e-12)


def test_tilts_rotate_about_closing_then_thickness_axes():
    rigid = _rigid()
    soft = Offsets(tilt_closing=10 * DEG).apply(rigid)
    # about the closing axis: the closing axis is unchanged, approach tilts by 10°
    assert np.allclose(soft.rotation[:, 1], rigid.rotation[:, 1], atol=1e-12)
    cos = float(soft.approach @ rigid.approach)
    assert math.isclose(math.degrees(math.acos(cos)), 10.0, abs_tol=1e-9)
    soft = Offsets(tilt_thickness=-20 * DEG).apply(rigid)
    assert np.allclose(soft.rotation[:, 2], rigid.rotation[:, 2], atol=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_inversion_round_trips_inside_bounds(seed):
    rng = np.random.default_rng(seed)
    values = {k: rng.uniform(lo, hi) for k, (lo, hi) in BOUNDS.items()}
    off = Offsets(**values)
    back = offsets_between(_rigid(), off.apply(_rigid()))
    for k in values:
        assert math.isclose(getattr(back, k), values[k], abs_tol=1e-9), k


def test_roll_from_the_gizmo_is_dropped():
    roll = quat_from_axis_angle([1, 0, 0], 0.4)
    off = offsets_from_local(roll, [0.01, 0, 0])
    assert off.tilt_closing == pytest.approx(0, abs=1e-12)
    assert off.tilt_thickness == pytest.approx(0, abs=1e-12)
    assert off.depth == pytest.approx(0.01)


def test_clamp_enforces_absolute_bounds():
    off = Offsets(depth=0.5, lateral=-1.0, tilt_closing=2.0, tilt_thickness=-2.0).clamped()
    assert off.depth == pytest.approx(0.08)
    assert off.lateral == pytest.approx(-0.03)
    assert off.tilt_closing == pytest.approx(30 * DEG)
    assert off.tilt_thickness == pytest.approx(-30 * DEG)
    assert off.within_bounds()
    assert not Offsets(depth=-0.021).within_bounds()


def test_display_units_are_mm_and_degrees():
    d = Offsets(depth=0.0125, tilt_closing=15 * DEG).display()
    assert d["depth"] == pytest.approx(12.5)
    assert d["tilt_closing"] == pytest.approx(15.0)
    assert "+12.5 mm" in Offsets(depth=0.0125).describe()


def test_non_finite_offset_is_rejected_naming_the_field():
    with pytest.raises(ValueError, match="depth"):
        Offsets(depth=float("nan"))
    with pytest.raises(ValueError, match="unknown offset field"):
        Offsets().with_field("roll", 0.1)
