"""ftc_runtime.child: a real child process, its log, and the SIGINT -> SIGTERM -> SIGKILL stop."""

import signal
import sys

from ftc_runtime.child import ChildProcess, node_command, ros_args

# ignores SIGINT, exits 3 on SIGTERM; says so in its log
_STUBBORN = ("import signal, sys, time\n"
             "signal.signal(signal.SIGINT, signal.SIG_IGN)\n"
             "signal.signal(signal.SIGTERM, lambda *a: (print('term', flush=True), sys.exit(3)))\n"
             "print('rea' + 'dy', flush=True)\n"
             "while True: time.sleep(0.05)\n")


def test_stop_escalates_to_sigterm_when_sigint_is_ignored(tmp_path):
    child = ChildProcess("stubborn", [sys.executable, "-c", _STUBBORN], tmp_path / "s.log",
                         header=True).start({})
    assert child.wait_for_log("ready", 30.0), child.log()
    assert child.alive()
    assert child.stop(signal.SIGINT, 0.5, term_grace=10.0) == 3
    assert child.stop_sent and not child.alive()
    assert child.tail(2) == ["ready", "term"]
    assert child.log().startswith("$ " + sys.executable)


def test_stop_kills_what_ignores_both_signals(tmp_path):
    code = _STUBBORN.replace("lambda *a: (print('term', flush=True), sys.exit(3))", "signal.SIG_IGN")
    child = ChildProcess("deaf", [sys.executable, "-c", code], tmp_path / "d.log").start({})
    assert child.wait_for_log("ready", 30.0)
    assert child.stop(signal.SIGINT, 0.2, term_grace=0.2, kill_grace=10.0) == -signal.SIGKILL


def test_last_errors_start_at_the_traceback(tmp_path):
    code = "print('one'); print('two'); raise ValueError('bad value 7')"
    child = ChildProcess("fails", [sys.executable, "-u", "-c", code], tmp_path / "f.log").start({})
    assert child.wait(30.0) == 1
    errors = child.last_errors()
    assert errors[0].startswith("Traceback") and errors[-1] == "ValueError: bad value 7"
    assert not child.wait_for_log("never printed", 5.0)


def test_node_command_writes_ros_args():
    assert ros_args({"a": True, "b": [1.5, "x"], "c": "s"}, "f.yaml") == [
        "--ros-args", "--params-file", "f.yaml", "-p", "a:=true", "-p", 'b:=[1.5, "x"]',
        "-p", 'c:="s"']
    assert node_command("arm_sim.node", "--bag", 3)[:5] == [sys.executable, "-m", "arm_sim.node",
                                                          "--bag", "3"]
