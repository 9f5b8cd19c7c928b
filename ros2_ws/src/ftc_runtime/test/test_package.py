"""ftc_runtime is importable without starting ROS (rclpy only inside what needs it)."""

import subprocess
import sys


def test_importing_the_package_starts_no_ros():
    code = "import sys, ftc_runtime; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
