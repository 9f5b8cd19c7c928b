"""The paper's mathematics, pure numpy (no rclpy, no pybullet: a test proves it).

Lou, Wen, Shavetov, "Finite-Time Tracking Control in Robotic Arm with
Physical Constraints Under Disturbances", Mathematics 13(15) 2336, 2025 [1].
Equation numbers in docstrings are those of [1]; the decoded forms are those
of ``shared/spec/control_law.md``.
"""
