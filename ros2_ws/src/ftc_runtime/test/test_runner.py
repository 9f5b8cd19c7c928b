"""ftc_runtime.runner.run_node in a real process: signals, ticks, final stats, exit codes."""

import signal
import sys

import pytest

from ftc_runtime.child import ChildProcess

pytestmark = pytest.mark.ros

# a node whose tick counts slices and whose finish reports them; argv[1] picks the case
_APP = '''
import sys
from ftc_runtime.runner import NodeApp, run_node

class App(NodeApp):
    def __init__(self, context, stop):
        import rclpy
        self.node = rclpy.create_node("runner_test", context=context)
        self.stop, self.ticks = stop, 0
    def start(self, stop):
        print("started", flush=True)
    def tick(self):
        self.ticks += 1
        if sys.argv[1] == "ends" and self.ticks == 3:
            self.stop.request("done")
    def finish(self):
        print(f"finished after {self.ticks} ticks, reason {self.stop.reason}", flush=True)
        return 5 if sys.argv[1] == "ends" else None

def build(context, stop):
    return 2 if sys.argv[1] == "refuses" else App(context, stop)

sys.exit(run_node("runner_test", build, args=sys.argv[:1], slice_s=float(sys.argv[2])))
'''


@pytest.mark.parametrize("slice_s", ["0.05", "1.0"])
def test_sigterm_stops_in_order_and_exits_0(ros_env, tmp_path, slice_s):
    child = ChildProcess("app", [sys.executable, "-u", "-c", _APP, "runs", slice_s],
                         tmp_path / "app.log").start(ros_env)
    assert child.wait_for_log(lambda log: "started\n" in log, 60.0), child.log()
    # SIGTERM ends even a 1 s slice through the stop poller, well within the grace time
    assert child.stop(signal.SIGTERM, 30.0) == 0, child.log()
    log = child.log()
    assert "SIGTERM: stopping" in log and "reason SIGTERM" in log, log


def test_the_node_ends_its_own_run_and_sets_the_exit_code(ros_env, tmp_path):
    child = ChildProcess("app", [sys.executable, "-u", "-c", _APP, "ends", "0.05"],
                         tmp_path / "app.log").start(ros_env)
    assert child.wait(60.0) == 5, child.log()
    assert "finished after 3 ticks, reason done" in child.log()


def test_a_refused_start_is_its_exit_code(ros_env, tmp_path):
    child = ChildProcess("app", [sys.executable, "-u", "-c", _APP, "refuses", "0.05"],
                         tmp_path / "app.log").start(ros_env)
    assert child.wait(60.0) == 2, child.log()
    assert "finished" not in child.log()
