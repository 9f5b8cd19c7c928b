"""ftc_runtime.realtime: SCHED_FIFO applied when the OS permits, logged (never fatal) when not.

Real node processes (controller and simulator) started with
``realtime_priority``; their threads' policy and priority read from
``/proc/<pid>/task``. The OS is made to refuse for real: the child drops
``CAP_SYS_NICE`` from its capability bounding set and sets
``RLIMIT_RTPRIO`` to 0 before it executes the node, so even as root its
``sched_setscheduler(SCHED_FIFO)`` fails with ``EPERM``. No timing figure
is asserted (those are ``scripts/bench.py``'s).
"""

import os
import subprocess
import sys

import pytest

from ftc_runtime import realtime
from ftc_runtime.child import ChildProcess, node_command

_CAP_SYS_NICE = 23
_PR_CAPBSET_DROP = 24

# run argv[1:] without the right to real-time scheduling: CAP_SYS_NICE out of the bounding
# set (root keeps every other capability across exec) and RLIMIT_RTPRIO 0
_REFUSED = f'''
import ctypes, os, resource, sys
libc = ctypes.CDLL(None, use_errno=True)
if libc.prctl({_PR_CAPBSET_DROP}, {_CAP_SYS_NICE}, 0, 0, 0) != 0 and os.geteuid() == 0:
    sys.exit("cannot drop CAP_SYS_NICE: errno %d" % ctypes.get_errno())
resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
os.execv(sys.argv[1], sys.argv[1:])
'''

_NODES = {"ftc_controller": "ftc_controller.node", "arm_sim": "arm_sim.node"}


def _fifo_permitted() -> bool:
    code = "import os; os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))"
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def _threads(pid: int) -> dict:
    """``{tid: (name, policy, priority)}`` of process ``pid`` (policy without the
    ``SCHED_RESET_ON_FORK`` flag)."""
    out = {}
    for entry in os.listdir(f"/proc/{pid}/task"):
        tid = int(entry)
        try:
            with open(f"/proc/{pid}/task/{tid}/comm", encoding="utf-8") as f:
                name = f.read().strip()
            policy = os.sched_getscheduler(tid) & ~os.SCHED_RESET_ON_FORK
            out[tid] = (name, policy, os.sched_getparam(tid).sched_priority)
        except OSError:        # the thread ended meanwhile
            continue
    return out


def _locked_kb(pid: int) -> int:
    with open(f"/proc/{pid}/status", encoding="utf-8") as f:
        for line in f:
            if line.startswith("VmLck:"):
                return int(line.split()[1])
    return 0


def test_priority_zero_and_refusals_do_nothing_in_process():
    assert realtime.set_fifo(0) is None
    before = os.sched_getscheduler(0)
    assert realtime.apply_process(0) == ([], [])
    assert os.sched_getscheduler(0) == before
    r = realtime.Refusal("thread 'x' (tid 1)", "sched_setscheduler(SCHED_FIFO, 50)", 1)
    assert str(r) == ("sched_setscheduler(SCHED_FIFO, 50) refused for thread 'x' (tid 1): "
                      "EPERM (Operation not permitted)")


def test_a_refused_set_fifo_returns_the_refusal_with_its_errno():
    code = ("from ftc_runtime import realtime\n"
            "r = realtime.set_fifo(50)\n"
            "print(r.call, r.errno, r.thread.startswith(\"thread 'MainThread'\"))\n")
    res = subprocess.run([sys.executable, "-c", _REFUSED, sys.executable, "-c", code],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["sched_setscheduler(SCHED_FIFO,", "50)", "1", "True"], res.stdout



@pytest.mark.ros
@pytest.mark.parametrize("node", sorted(_NODES))
def test_realtime_priority_applies_sched_fifo_to_the_loop_threads(ros_env, tmp_path, node):
    if not _fifo_permitted():
        pytest.skip("SCHED_FIFO not permitted on this machine")
    child = ChildProcess(node, node_command(_NODES[node], params={"realtime_priority": 50}),
                         tmp_path / f"{node}.log").start(ros_env)
    try:
        assert child.wait_for_log("memory locked", 90.0), child.log()
        threads = _threads(child.pid)
        name, policy, prio = threads[child.pid]          # the executor's (main) thread
        assert (policy, prio) == (os.SCHED_FIFO, 50), threads
        # what the loop's thread creates (a busy child, a helper thread) starts at normal scheduling
        assert os.sched_getscheduler(child.pid) & os.SCHED_RESET_ON_FORK
        dds = {tid: t for tid, t in threads.items() if t[0].startswith("dds.")}
        assert any(t[0].startswith("dds.shm.") for t in dds.values()), threads
        assert all(t[1:] == (os.SCHED_FIFO, 50) for t in dds.values()), dds
        assert _locked_kb(child.pid) > 0
        assert "refused" not in child.log()
    finally:
        assert child.stop() == 0, child.log()
        child.close()


@pytest.mark.ros
def test_the_simulator_keeps_its_executor_and_dds_threads_at_normal_scheduling(ros_env, tmp_path):
    # realtime_dds false: arm_sim's realtime_priority is its stepping thread's alone
    # (arm_sim/stepping.py), its executor and Fast DDS threads stay at normal scheduling
    params = {"realtime_priority": 50, "realtime_dds": False}
    child = ChildProcess("arm_sim", node_command("arm_sim.node", params=params),
                         tmp_path / "sim.log").start(ros_env)
    try:
        assert child.wait_for_log("realtime_priority 0: normal scheduling", 90.0), child.log()
        threads = _threads(child.pid)
        dds = {tid: t for tid, t in threads.items() if t[0].startswith("dds.")}
        assert dds and all(t[1] == os.SCHED_OTHER for t in dds.values()), dds
        assert threads[child.pid][1] == os.SCHED_OTHER, threads
    finally:
        assert child.stop() == 0, child.log()
        child.close()


@pytest.mark.ros
def test_realtime_priority_zero_keeps_normal_scheduling(ros_env, tmp_path):
    child = ChildProcess("ftc_controller",
                         node_command("ftc_controller.node", params={"realtime_priority": 0}),
                         tmp_path / "ctl.log").start(ros_env)
    try:
        assert child.wait_for_log("realtime_priority 0: normal scheduling", 90.0), child.log()
        threads = _threads(child.pid)
        assert all(t[1] == os.SCHED_OTHER for t in threads.values()), threads
    finally:
        assert child.stop() == 0, child.log()
        child.close()


@pytest.mark.ros
def test_a_refusal_by_the_os_is_logged_and_the_node_runs_on(ros_env, tmp_path):
    cmd = [sys.executable, "-c", _REFUSED,
           *node_command("ftc_controller.node", params={"realtime_priority": 50})]
    child = ChildProcess("ftc_controller", cmd, tmp_path / "ctl.log").start(ros_env)
    try:
        assert child.wait_for_log("waiting for /joint_states", 90.0), child.log()
        assert child.wait_for_log("realtime_priority 50: sched_setscheduler(SCHED_FIFO, 50) "
                                  "refused for thread 'MainThread'", 30.0), child.log()
        log = child.log()
        assert "EPERM (Operation not permitted); normal scheduling" in log, log
        assert "refused for thread 'dds." in log, log
        assert child.alive(), log
        threads = _threads(child.pid)
        assert all(t[1] == os.SCHED_OTHER for t in threads.values()), threads
    finally:
        assert child.stop() == 0, child.log()
        child.close()
