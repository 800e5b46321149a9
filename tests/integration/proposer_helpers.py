"""Ground-truth grasp quality on synthetic scenes (the scene knows each true mesh and pose).

For a grasp in the camera frame with the detector's finger contacts ``c_left, c_right``:

* **surface**: each contact's distance to the true mesh (camera frame) ≤ ``tol`` (5 mm);
* **friction cone**: the true face normal at the closest surface point of the left contact
  lies within ``atan(μ)`` of ``−y`` (closing axis, outward from the object towards the left
  finger), the right one within ``atan(μ)`` of ``+y``;
* **quality**: ``1.1 − max(tan θ_left, tan θ_right)`` from the true normals (GraspNet-style);
* **penetration**: a surface sample (≈1.5 mm spacing) of the true mesh inside the rigid
  gripper's collision boxes shrunk by ``shrink`` (1 mm) — or the box centres inside the
  mesh — is a collision; the full gripper mesh (with hand) must not reach below the table
  (base z < −``shrink``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from collector.grasping import GraspGroup
from collector.grasping.grippers import rigid_collision_boxes, rigid_gripper_mesh
from collector.objects import get_object


@dataclass
class GroundTruth:
    mesh_cam: trimesh.Trimesh  # all objects, camera frame
    surface: np.ndarray  # dense surface samples, camera frame
    T_base_camera: object
    raycast: object = None  # open3d RaycastingScene of mesh_cam


def _closest(gt: GroundTruth, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance to the true surface and the id of the closest triangle (open3d)."""
    import open3d as o3d

    q = o3d.core.Tensor(np.asarray(points, np.float32))
    ans = gt.raycast.compute_closest_points(q)
    cp = ans["points"].numpy()
    tri = ans["primitive_ids"].numpy().astype(np.int64)
    return np.linalg.norm(cp - points, axis=1), tri


def ground_truth(frame) -> GroundTruth:
    spec = frame.scene_spec
    T_cb = frame.T_base_camera.inverse()
    meshes = []
    for obj in spec.objects:
        m = get_object(obj.name).mesh().copy()
        m.apply_transform((T_cb @ obj.pose).as_matrix())
        meshes.append(m)
    mesh = trimesh.util.concatenate(meshes)
    count = int(min(200_000, max(20_000, mesh.area / (0.0015**2))))
    surface, _ = trimesh.sample.sample_surface(mesh, count, seed=0)
    import open3d as o3d

    rc = o3d.t.geometry.RaycastingScene()
    rc.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    return GroundTruth(mesh, surface, frame.T_base_camera, rc)


def contact_metrics(gg: GraspGroup, gt: GroundTruth, mu: float = 0.5, tol: float = 0.005):
    """(ok (N,) bool, quality (N,), distance (N, 2), angle (N, 2) radians)."""
    n = len(gg)
    contacts = gg.extras["contacts"].reshape(-1, 3)
    dist, tri = _closest(gt, contacts)
    normals = gt.mesh_cam.face_normals[tri].reshape(n, 2, 3)
    y = gg.rotation_matrices[:, :, 1]
    cos_l = np.sum(normals[:, 0] * -y, axis=1)
    cos_r = np.sum(normals[:, 1] * y, axis=1)
    ang = np.arccos(np.clip(np.stack([cos_l, cos_r], axis=1), -1, 1))
    dist = dist.reshape(n, 2)
    cone = np.arctan(mu)
    ok = np.all(dist <= tol, axis=1) & np.all(ang <= cone, axis=1)
    tan = np.tan(np.minimum(ang, np.deg2rad(89.0)))
    quality = 1.1 - np.max(tan, axis=1)
    return ok, quality, dist, ang


def penetrations(gg: GraspGroup, gt: GroundTruth, shrink: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """(hits_object (N,), below_table (N,)) per grasp."""
    import open3d as o3d

    n = len(gg)
    hit = np.zeros(n, bool)
    below = np.zeros(n, bool)
    R, t = gg.rotation_matrices, gg.translations
    T_bc = gt.T_base_camera
    for i in range(n):
        local = (gt.surface - t[i]) @ R[i]
        centres = []
        for lo, hi in rigid_collision_boxes(gg.widths[i], gg.depths[i]):
            inside = np.all((local > lo + shrink) & (local < hi - shrink), axis=1)
            hit[i] |= bool(inside.any())
            centres.append((lo + hi) / 2)
        c_cam = np.asarray(centres) @ R[i].T + t[i]
        occ = gt.raycast.compute_occupancy(o3d.core.Tensor(c_cam.astype(np.float32))).numpy()
        hit[i] |= bool(np.any(occ > 0.5))
        hand = rigid_gripper_mesh(gg.widths[i], gg.depths[i], hand=True)
        v_cam = hand.vertices @ R[i].T + t[i]
        z_base = T_bc.transform_points(v_cam)[:, 2]
        below[i] = bool(np.min(z_base) < -shrink)
    return hit, below
