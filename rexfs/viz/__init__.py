"""Pictures: grasps, closures, reachability maps and postures (matplotlib)."""
