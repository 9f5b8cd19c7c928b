"""The physical floor of the loop: a bare rclpy JointState -> command ping-pong.

Two processes, the same messages, QoS and executor as the system
(``ftc_msgs_py``), and nothing else: the ``ping`` side publishes a
``sensor_msgs/JointState`` every millisecond on absolute deadlines and times
the ``std_msgs/Float64MultiArray`` that the ``pong`` side sends back at once.
``scripts/bench.py`` divides the system's JointState -> command latency by
this round trip (goal <= 1.3). Both sides run as the nodes do
(``ftc_runtime.realtime``): with ``realtime_priority`` > 0 (default 50, the
nodes' default) the executor's thread, the Fast DDS threads and the ping's
pacing thread run SCHED_FIFO and memory is locked, when the OS permits; the
floor under load is then the floor of what the nodes can do.

    python -m studies.bench.pingpong --seconds 10          # starts the pong side itself
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time

from studies._entry import enter_venv

if __name__ == "__main__":  # before numpy and the packages: inside .venv
    enter_venv()

import numpy as np  # noqa: E402

from ftc_msgs_py import dds, names, qos  # noqa: E402
from ftc_msgs_py.convert import fill_command, fill_joint_state, make_command, make_joint_state  # noqa: E402
from ftc_runtime import realtime  # noqa: E402

#: the nodes' default ``realtime_priority`` (arm_sim, ftc_controller)
REALTIME_PRIORITY = 50

__all__ = ["run_ping", "run_pong", "measure", "wait_until", "main"]

_PING_TOPIC = "/ftc_pingpong/joint_states"
_PONG_TOPIC = "/ftc_pingpong/commands"


def wait_until(deadline: float) -> None:
    """Sleep, then spin the last 0.2 ms, until ``time.perf_counter()`` reaches ``deadline``."""
    while True:
        left = deadline - time.perf_counter()
        if left <= 0:
            return
        if left > 0.0003:
            time.sleep(left - 0.0002)


def _realtime(priority: int) -> list[str]:
    """This thread and the DDS threads SCHED_FIFO, memory locked; the refusals as text."""
    return [str(r) for r in realtime.apply_process(priority)[1]]


def run_pong(seconds: float, realtime_priority: int = REALTIME_PRIORITY) -> None:
    """Answer every JointState with a two-value command until ``seconds`` pass."""
    import rclpy
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from rclpy.executors import ExternalShutdownException

    rclpy.init()
    node = rclpy.create_node("ftc_pong")
    reply = make_command(len(names.JOINTS))
    pub = node.create_publisher(Float64MultiArray, _PONG_TOPIC, qos.profile(names.TOPIC_COMMANDS))

    def on_state(msg):
        fill_command(reply, msg.position)
        pub.publish(reply)

    node.create_subscription(JointState, _PING_TOPIC, on_state, qos.profile(names.TOPIC_JOINT_STATES))
    executor = EventsExecutor()
    executor.add_node(node)
    for text in _realtime(realtime_priority):
        sys.stderr.write(f"pong: {text}\n")
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline and rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def run_ping(seconds: float, rate_hz: float = 1000.0, match_timeout: float = 10.0,
             realtime_priority: int = REALTIME_PRIORITY) -> dict:
    """Publish at ``rate_hz`` for ``seconds`` after matching; round trips in microseconds."""
    import rclpy
    import rclpy.task
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("ftc_ping")
    pub = node.create_publisher(JointState, _PING_TOPIC, qos.profile(names.TOPIC_JOINT_STATES))
    sent: dict[int, float] = {}
    rtts: list[float] = []
    lock = threading.Lock()

    def on_reply(msg):
        now = time.perf_counter()
        key = int(round(msg.data[0]))
        with lock:
            t0 = sent.pop(key, None)
        if t0 is not None:
            rtts.append((now - t0) * 1e6)

    node.create_subscription(Float64MultiArray, _PONG_TOPIC, on_reply, qos.profile(names.TOPIC_COMMANDS))
    executor = EventsExecutor()
    executor.add_node(node)
    done = rclpy.task.Future()
    # The worker signals the end with an Event that a 20 Hz timer polls, so
    # the future completes on the executor's own thread: set_result from
    # another thread deadlocks rclpy 7.1's EventsExecutor, which also has no
    # guard conditions.
    finished = threading.Event()

    def poll_finished():
        if finished.is_set() and not done.done():
            done.set_result(True)

    node.create_timer(0.05, poll_finished)
    steps = int(seconds * rate_hz)
    failure: list[str] = []

    def publisher_loop():
        # Paced on absolute deadlines in its own thread; the main thread spins
        # the executor (shutting an EventsExecutor down from another thread hangs).
        refused = realtime.set_fifo(realtime_priority, name="the pacing thread")
        if refused is not None:
            refusals.append(str(refused))
        try:
            t_end = time.monotonic() + match_timeout
            while pub.get_subscription_count() == 0 or node.count_publishers(_PONG_TOPIC) == 0:
                if time.monotonic() > t_end:
                    failure.append(f"pong side did not match within {match_timeout:.0f} s")
                    return
                time.sleep(0.01)
            time.sleep(0.3)  # let the reverse direction match too
            msg = make_joint_state(names.JOINTS)
            period = 1.0 / rate_hz
            start = time.perf_counter()
            for k in range(steps):
                wait_until(start + k * period)
                fill_joint_state(msg, k * period, [float(k), 0.0], [0.0, 0.0], [0.0, 0.0])
                with lock:
                    sent[k] = time.perf_counter()
                pub.publish(msg)
            time.sleep(0.05)
        finally:
            finished.set()

    refusals = _realtime(realtime_priority)
    worker = threading.Thread(target=publisher_loop, daemon=True)
    worker.start()
    try:
        while not done.done():  # without a timeout rclpy 7.1's EventsExecutor never returns
            executor.spin_until_future_complete(done, timeout_sec=0.5)
    finally:
        worker.join(timeout=1.0)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    if failure:
        raise RuntimeError(failure[0])
    arr = np.asarray(rtts)
    return {
        "sent": steps,
        "answered": int(arr.size),
        "p50": float(np.percentile(arr, 50)) if arr.size else float("nan"),
        "p99": float(np.percentile(arr, 99)) if arr.size else float("nan"),
        "max": float(arr.max()) if arr.size else float("nan"),
        "realtime_priority": realtime_priority, "realtime_refused": refusals,
    }


def measure(seconds: float = 10.0, env: dict | None = None,
            realtime_priority: int = REALTIME_PRIORITY) -> dict:
    """Run both sides, each a child process (the caller's scheduling stays as it is), and
    return the ping statistics."""
    env = dict(os.environ if env is None else env)
    dds.ensure_local_dds(env)
    dds.adopt(env)
    prio = ["--realtime-priority", str(realtime_priority)]
    pong = subprocess.Popen([sys.executable, "-m", "studies.bench.pingpong", "--role", "pong",
                             "--seconds", str(seconds + 15), *prio], env=env)
    try:
        ping = subprocess.run([sys.executable, "-m", "studies.bench.pingpong", "--role", "ping",
                               "--seconds", str(seconds), *prio], env=env, capture_output=True,
                              text=True, timeout=seconds + 120)
        if ping.returncode != 0:
            raise RuntimeError(f"ping side exited {ping.returncode}: {ping.stderr[-2000:]}")
        return json.loads(ping.stdout.strip().splitlines()[-1])
    finally:
        pong.terminate()
        try:
            pong.wait(5)
        except subprocess.TimeoutExpired:
            pong.kill()


def main(argv: list[str] | None = None) -> int:
    dds.ensure_local_dds()
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--role", choices=("both", "ping", "pong"), default="both",
                    help="both: ping here, pong in a child process (default); ping or pong: one side only")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the ping-pong (default %(default)s)")
    ap.add_argument("--realtime-priority", type=int, default=REALTIME_PRIORITY,
                    help="SCHED_FIFO priority of both sides when permitted, as the nodes' "
                         "realtime_priority (default %(default)s; 0: normal scheduling)")
    args = ap.parse_args(argv)
    prio = args.realtime_priority
    if args.role == "pong":
        run_pong(args.seconds, prio)
        return 0
    result = (run_ping(args.seconds, realtime_priority=prio) if args.role == "ping"
              else measure(args.seconds, realtime_priority=prio))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
