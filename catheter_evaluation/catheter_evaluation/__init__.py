"""make eval: the navigator against a kinematic baseline on generated anatomies, offline (no ROS)."""
