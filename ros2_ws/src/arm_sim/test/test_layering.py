"""A simulator never imports a controller: arm_sim loads no ftc_controller module, and its package.xml names none."""

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

PACKAGE_XML = Path(__file__).resolve().parent.parent / "package.xml"


def test_importing_arm_sim_node_loads_no_ftc_controller_module():
    code = ("import sys, arm_sim.node, arm_sim.sim\n"
            "print(sorted(n for n in sys.modules if n.split('.')[0] == 'ftc_controller'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_package_xml_does_not_depend_on_the_controller():
    deps = {e.text.strip() for e in ET.parse(PACKAGE_XML).getroot() if e.tag.endswith("depend") and e.text}
    assert "ftc_controller" not in deps
    assert "arm_scenario" in deps
