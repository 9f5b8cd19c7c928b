"""studies.bench.procs: the queue-depth experiment really changes the controller's depth."""

from __future__ import annotations

import subprocess
import sys

from studies.bench import procs


def test_depth_patch_deepens_only_the_joint_states_subscription():
    # ftc_msgs_py.qos.latest_profile forces depth 1 for /joint_states; the experiment's
    # "depth 10" arm ran at depth 1 while the patch set qos._DEPTHS (shadowed by it)
    code = procs.depth_patch(10) + (
        "print(q.latest_profile('/joint_states').depth, q.latest_profile('/clock').depth)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["10", "1"]
