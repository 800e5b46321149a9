"""Built-in proposer on flat objects lying on the table, seen from the synthetic top-down camera.

A parallel jaw (aperture ≤ 100 mm, fingers 10 × 20 × 60 mm) coming from above straddles a
plate's narrow side with its tips a few mm above the table and contacts on the side walls.
The camera sees only the top face: the side walls come from the occlusion shadows behind the
silhouette, which for an object thinner than the detector's depth-jump threshold (10 mm) is
found against the table (``occlusion_shadows(..., table_silhouettes=True)``).

Checks per scene (seeds 0–2), against the true mesh and pose:

* grasp counts after 3 cm / 30° NMS (a 120 × 80 mm plate fits only a handful of distinct
  straddling grasps: centres along its 120 mm length, closing within ≈ ±15° of its short side);
* both contacts within 5 mm of a true **side** face (|n·up| < 0.5) and the closing axis within
  the friction cone (μ = 0.5) of that face's normal;
* no gripper box penetrates the mesh, nothing reaches under the table.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from collector.camera import make_scene, render_scene
from collector.grasping import AntipodalDetector, propose_for_frame
from collector.grasping.grippers import MAX_WIDTH
from tests.integration.proposer_helpers import ground_truth, penetrations

SEEDS = (0, 1, 2)
PLATE = "plate_120x80x10"
WIDE_PLATE = "plate_200x100x15"  # narrow side = the 100 mm aperture: no clearance left


def _side_faces(gt, frame) -> tuple[trimesh.Trimesh, np.ndarray]:
    """The true mesh's side faces (normal within 60° of horizontal) in the camera frame."""
    up = frame.T_base_camera.inverse().as_matrix()[:3, :3] @ np.array([0.0, 0.0, 1.0])
    side = np.abs(gt.mesh_cam.face_normals @ up) < 0.5
    sub = gt.mesh_cam.submesh([np.flatnonzero(side)], append=True)
    return sub, up


def _side_metrics(gg, gt, frame, mu: float = 0.5):
    """(distance (N, 2) to the nearest side face, angle (N, 2) to that face's normal)."""
    import open3d as o3d

    sub, _ = _side_faces(gt, frame)
    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(o3d.core.Tensor(np.asarray(sub.vertices, np.float32)),
                     o3d.core.Tensor(np.asarray(sub.faces, np.uint32)))
    c = gg.extras["contacts"].reshape(-1, 3).astype(np.float32)
    ans = rc.compute_closest_points(o3d.core.Tensor(c))
    dist = np.linalg.norm(ans["points"].numpy() - c, axis=1).reshape(-1, 2)
    nrm = sub.face_normals[ans["primitive_ids"].numpy().astype(np.int64)].reshape(-1, 2, 3)
    y = gg.rotation_matrices[:, :, 1]
    cos = np.stack([np.sum(nrm[:, 0] * -y, axis=1), np.sum(nrm[:, 1] * y, axis=1)], axis=1)
    return dist, np.arccos(np.clip(cos, -1.0, 1.0))


@pytest.fixture(scope="module")
def scenes():
    det = AntipodalDetector()
    out = {}
    for name in (PLATE, WIDE_PLATE):
        for seed in SEEDS:
            frame = render_scene(make_scene([name], seed))
            out[name, seed] = (frame, propose_for_frame(frame, det, top=20), ground_truth(frame))
    return out


def test_plate_gets_straddling_grasps_in_every_scene(scenes):
    counts = [len(scenes[PLATE, s][1]) for s in SEEDS]
    # before the thin-silhouette shadows and the centred placement: 0, 1, 1
    assert min(counts) >= 3, counts
    assert sum(counts) >= 12, counts


@pytest.mark.parametrize("seed", SEEDS)
def test_plate_grasps_come_from_above_and_the_best_straddles_the_short_side(scenes, seed):
    frame, gg, gt = scenes[PLATE, seed]
    assert len(gg) > 0
    _, up = _side_faces(gt, frame)
    R = gg.rotation_matrices
    assert np.all(R[:, :, 0] @ up < -0.8)  # approach from above (within ≈ 37° of vertical)
    assert np.all((gg.widths > 0) & (gg.widths <= MAX_WIDTH + 1e-9))
    assert 0.08 < gg.widths[0] <= MAX_WIDTH + 1e-9  # the best one spans the 80 mm side


def test_plate_contacts_on_true_side_faces_within_friction_cone(scenes):
    """Every contact lies within 5 mm of a true side face; the two best-ranked grasps of each
    scene and most of all are within the friction cone (μ = 0.5) of the true side normals
    (the low-ranked rest include corner grasps at ≈ 45°, see the report)."""
    oks = []
    for seed in SEEDS:
        frame, gg, gt = scenes[PLATE, seed]
        dist, ang = _side_metrics(gg, gt, frame)
        assert np.all(dist <= 0.005), (seed, np.round(dist * 1000, 1).tolist())
        ok = np.all(ang <= np.arctan(0.5), axis=1)
        assert ok[:2].all(), (seed, np.degrees(ang).round().tolist())
        oks.append(ok)
    assert np.concatenate(oks).mean() >= 0.6


@pytest.mark.parametrize("name", [PLATE, WIDE_PLATE])
@pytest.mark.parametrize("seed", SEEDS)
def test_flat_grasps_penetrate_neither_table_nor_mesh(scenes, name, seed):
    _, gg, gt = scenes[name, seed]
    if name == WIDE_PLATE:
        # its 100 mm narrow side leaves no clearance in a 100 mm aperture: nothing to propose
        assert len(gg) == 0
        return
    hit, below = penetrations(gg, gt)
    assert not hit.any(), np.flatnonzero(hit).tolist()
    assert not below.any(), np.flatnonzero(below).tolist()
