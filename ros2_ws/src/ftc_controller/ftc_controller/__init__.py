"""Finite-time constrained tracking controller (Lou, Wen, Shavetov 2025) as a pure numpy core and an rclpy node."""
