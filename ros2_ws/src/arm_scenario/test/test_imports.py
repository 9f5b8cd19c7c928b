"""arm_scenario sits below simulator and controller: it imports numpy and PyYAML, nothing of ROS or of them."""

import pkgutil
import subprocess
import sys

import arm_scenario

MODULES = sorted(m.name for m in pkgutil.iter_modules(arm_scenario.__path__))


def test_every_module_is_listed():
    # the shared package's modules (a new one joins the import check below by itself)
    assert {"model", "urdf", "expr", "signals", "signal_check", "scenario", "metrics"} <= set(MODULES)


def test_importing_arm_scenario_loads_no_ros_no_pybullet_and_no_project_package():
    code = ("import sys, importlib\n"
            f"for m in {MODULES!r}: importlib.import_module('arm_scenario.' + m)\n"
            "bad = sorted({n.split('.')[0] for n in sys.modules}\n"
            "             & {'rclpy', 'pybullet', 'ftc_controller', 'arm_sim', 'ftc_tools', 'ftc_msgs_py'})\n"
            "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
