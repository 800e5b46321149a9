"""Getting scenes and grasps: geometry, camera, point clouds, objects, proposers, robots."""
