"""pybullet two-link arm standing in for a ros2_control robot (JointState out, effort commands in)."""
