"""The core is pure numpy: importing every module of ftc_controller.core loads neither rclpy nor pybullet."""

import subprocess
import sys

CORE = ("mapping", "rbf", "observer", "law", "presets", "discrete", "offline")


def test_importing_the_core_does_not_import_rclpy_or_pybullet():
    code = ("import sys, importlib\n"
            f"for m in {CORE!r}: importlib.import_module('ftc_controller.core.' + m)\n"
            "bad = sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'pybullet', 'rclpy_message'))\n"
            "print(len([n for n in sys.modules if n.startswith('ftc_controller.core.')]), bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    count, bad = out.stdout.strip().split(" ", 1)
    assert int(count) >= len(CORE)
    assert bad == "[]"
