"""Object library: names, categories, masses, meshes, resting poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from collector.objects import (
    CATEGORIES,
    PRIMITIVE_DENSITY,
    UnknownObjectError,
    footprint_radius,
    get_object,
    is_stable,
    list_objects,
    rest_rotation,
    resting_pose,
)


def test_library_has_78_ycb_meshes_and_primitives_of_every_category():
    objs = list_objects()
    ycb = [o for o in objs if o.source == "ycb"]
    prim = [o for o in objs if o.source == "primitive"]
    assert len(ycb) == 78
    assert {"cylindrical", "rectangular", "spherical", "flat"} <= {o.category for o in prim}
    names = [o.name for o in objs]
    assert len(set(names)) == len(names)
    assert "005_tomato_soup_can" in names and "cylinder_r30_h120" in names
    for o in objs:
        assert o.category in CATEGORIES
        assert 0.001 < o.mass < 2.0, o
        assert o.mesh_ref == f"{o.source}:{o.name}"
    assert list_objects(source="ycb") == ycb
    assert all(o.category == "flat" for o in list_objects(category="flat"))


def test_ycb_mass_table_and_categories():
    can = get_object("005_tomato_soup_can")
    assert can.category == "cylindrical" and can.source == "ycb"
    assert can.mass == pytest.approx(0.349)
    assert get_object("003_cracker_box").category == "rectangular"
    assert get_object("056_tennis_ball").category == "spherical"


def test_unknown_names_raise_naming_the_object():
    with pytest.raises(UnknownObjectError, match="'nope'") as ei:
        get_object("nope")
    assert isinstance(ei.value, ValueError) and ei.value.name == "nope"
    with pytest.raises(UnknownObjectError, match="5–400 mm"):
        get_object("cylinder_r1_h100")
    with pytest.raises(UnknownObjectError, match="plate"):
        get_object("plate_100x100x50")
    with pytest.raises(UnknownObjectError):
        resting_pose("box_1x2")


@pytest.mark.parametrize(
    "name, extents, volume",
    [
        ("cylinder_r25_h80", (0.05, 0.05, 0.08), math.pi * 0.025**2 * 0.08),
        ("box_60x40x120", (0.06, 0.04, 0.12), 0.06 * 0.04 * 0.12),
        ("sphere_r35", (0.07, 0.07, 0.07), 4 / 3 * math.pi * 0.035**3),
        ("plate_150x150x8", (0.15, 0.15, 0.008), 0.15 * 0.15 * 0.008),
    ],
)
def test_primitive_meshes_in_metres_bottom_on_origin_mass_from_density(name, extents, volume):
    spec = get_object(name)
    mesh = spec.mesh()
    np.testing.assert_allclose(mesh.extents, extents, rtol=0.01)
    assert mesh.bounds[0][2] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose((mesh.bounds[0][:2] + mesh.bounds[1][:2]) / 2, 0, atol=1e-9)
    assert spec.mass == pytest.approx(volume * PRIMITIVE_DENSITY, rel=0.02)


def test_mesh_is_cached_but_callers_get_a_copy():
    a = get_object("box_50x50x100").mesh()
    a.apply_translation((1.0, 0, 0))
    b = get_object("box_50x50x100").mesh()
    assert b.bounds[0][0] == pytest.approx(-0.025)


@pytest.mark.parametrize(
    "name", ["005_tomato_soup_can", "003_cracker_box", "032_knife", "051_large_clamp",
             "011_banana", "box_60x40x120", "sphere_r25"]
)
def test_resting_pose_lowest_point_on_table_centred_and_stable(name):
    x, y, yaw = 0.07, -0.03, 0.8
    mesh = get_object(name).mesh()
    mesh.apply_transform(resting_pose(name, x, y, yaw).as_matrix())
    assert mesh.bounds[0][2] == pytest.approx(0.0, abs=1e-9)
    assert is_stable(mesh), f"{name} would tip over"
    # the footprint stays within footprint_radius of (x, y) at any yaw
    r = np.linalg.norm(mesh.vertices[:, :2] - [x, y], axis=1).max()
    assert r <= footprint_radius(name) + 1e-9


def test_resting_pose_yaw_turns_about_vertical_and_unstable_scans_are_rotated():
    p0 = resting_pose("box_60x40x120", 0, 0, 0.0)
    p1 = resting_pose("box_60x40x120", 0, 0, 0.5)
    assert p1.angle_to(p0) == pytest.approx(0.5)
    np.testing.assert_allclose(p1.rotation[:, 2], [0, 0, 1], atol=1e-12)
    assert np.allclose(rest_rotation("005_tomato_soup_can"), np.eye(3))
    assert not np.allclose(rest_rotation("032_knife"), np.eye(3))  # its scan pose tips over
    with pytest.raises(ValueError, match="finite"):
        resting_pose("box_60x40x120", float("nan"))
