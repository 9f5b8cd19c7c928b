"""State 0 is not lost at the start of a run, and the realtime clock waits for its answer.

The race this guards against (seen in ``scripts/start_system.py`` runs): the
simulator started while the controller's JointState reader was in the ROS graph
but not yet matched (or not there at all while another reader, the recorder's,
was), so the first states went nowhere; the arm, with zero torque, left its
velocity bound at t = 43 ms and the controller, which engages only inside the
bounds, never stepped. Here a scripted controller creates its reader only after
the start was asked for: the simulator must hold state 0 until that reader has
matched, and start its realtime clock only at the answer to state 0, which the
controller sends late on purpose. No timing is asserted, only order: nothing
before the reader exists, state 0 first, state 1 after the answer.
"""

from __future__ import annotations

import os
import threading
import time

import pytest

pytestmark = pytest.mark.ros

DT = 1e-3                 # arm_sim rate_hz default
ANSWER_DELAY_S = 0.3      # the scripted controller answers state 0 this late
DURATION = 0.3            # sim seconds of each run


class _Peer:
    """A node of this process (own context, the test's domain) recording JointStates.

    ``command=True`` gives it a command publisher; :meth:`read` creates its
    JointState reader (depth 1, as ``ftc_controller``'s; the recorder-like peer
    gets a deep one). ``answer=True``: it answers every state with a command,
    state 0 only after ``ANSWER_DELAY_S``.
    """

    def __init__(self, env, name, *, command=False, answer=False, deep=False, every=True):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray
        from std_srvs.srv import Trigger

        from ftc_msgs_py import names, qos

        os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=int(env["ROS_DOMAIN_ID"]),
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.ctx)
        self.lock = threading.Lock()
        self.states: list[tuple[float, float]] = []   # (monotonic receive time, stamp)
        self.answered_at: float | None = None          # when state 0 was answered
        self.answers_to_0: list[float] = []            # ... each time (a reset sends it again)
        self.answer = answer
        self.every = every             # answer every state, or state 0 (of each run) only
        self.deep = deep
        self.sub = None
        self._msg = Float64MultiArray
        self.pub = (self.node.create_publisher(Float64MultiArray, names.TOPIC_COMMANDS,
                                               qos.profile(names.TOPIC_COMMANDS))
                    if command else None)
        # made now, not at the call: a response to a client reader the service has not
        # matched yet is dropped (ros2/rmw_fastrtps#390)
        self._start = self.node.create_client(Trigger, f"/{names.NODE_SIM}/start")
        self._reset = self.node.create_client(Trigger, f"/{names.NODE_SIM}/reset")
        self._trigger = Trigger
        self.executor = SingleThreadedExecutor(context=self.ctx)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            while self.ctx.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - the context is gone
            pass

    def read(self) -> None:
        """Create the JointState reader now."""
        from sensor_msgs.msg import JointState

        from ftc_msgs_py import names, qos

        prof = (qos.recorder_profile if self.deep else qos.latest_profile)(names.TOPIC_JOINT_STATES)
        self.sub = self.node.create_subscription(JointState, names.TOPIC_JOINT_STATES,
                                                 self._on_state, prof)

    def _on_state(self, msg) -> None:
        from ftc_msgs_py.convert import stamp_to_sec

        t = stamp_to_sec(msg.header.stamp)
        with self.lock:
            self.states.append((time.monotonic(), t))
        if self.answer:
            if t == 0.0:
                time.sleep(ANSWER_DELAY_S)        # a slow first step (of each run)
                with self.lock:
                    self.answered_at = time.monotonic()
                    self.answers_to_0.append(self.answered_at)
            elif not self.every:
                return
            cmd = self._msg()
            cmd.data = [0.0, 0.0]
            self.pub.publish(cmd)

    def snapshot(self) -> list[tuple[float, float]]:
        with self.lock:
            return list(self.states)

    def call_start(self, timeout: float = 30.0):
        return self._call(self._start, timeout)

    def call_reset(self, timeout: float = 30.0):
        return self._call(self._reset, timeout)

    def _call(self, client, timeout: float):
        if not client.wait_for_service(timeout_sec=timeout):
            raise TimeoutError(f"no {client.srv_name} service")
        future = client.call_async(self._trigger.Request())
        deadline = time.monotonic() + timeout
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        return future.result()

    def close(self) -> None:
        import rclpy

        rclpy.try_shutdown(context=self.ctx)
        self._thread.join(timeout=5)
        self.node.destroy_node()


def _wait(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise TimeoutError(f"timed out waiting for {what}")


@pytest.fixture
def peers(ros_env):
    made = []

    def make(name, **kw) -> _Peer:
        p = _Peer(ros_env, name, **kw)
        made.append(p)
        return p

    yield make
    for p in made:
        p.close()


@pytest.mark.parametrize("how, late", [("wait_for_start", "controller"),
                                       ("wait_for_controller", "controller"),
                                       ("wait_for_start", "recorder")])
def test_state_0_waits_for_the_late_reader_and_the_clock_for_the_answer(sim_process, peers,
                                                                         how, late):
    """``late``: whose JointState reader appears only after the start was asked for.

    "controller": the recorder's reader is matched, and one matched reader must
    not be enough. "recorder": the controller is complete, and the simulator,
    told to wait for two readers (``wait_for_readers``, as the launcher does),
    must wait for the recorder's too.
    """
    recorder = peers("fake_recorder", deep=True)
    ctl = peers("fake_controller", command=True, answer=True)
    (ctl if late == "recorder" else recorder).read()
    # first_answer_timeout well above the scripted controller's delay: the order asserted
    # below must not depend on how fast this loaded machine answers
    params = {"clock": "realtime", "duration": DURATION, "wait_for_controller": 60.0,
              "wait_for_readers": 2 if late == "recorder" else 1,
              "first_answer_timeout": 30.0}
    if how == "wait_for_start":
        params["wait_for_start"] = True
    sim = sim_process(**params)
    early = ctl if late == "recorder" else recorder
    _wait(lambda: early.sub.get_publisher_count() > 0 and ctl.pub.get_subscription_count() > 0,
          60.0, "the simulator to match the peers")
    if how == "wait_for_start":
        res = ctl.call_start()
        assert res.success, res.message
    time.sleep(1.0)                            # time enough for a start that does not wait
    assert not early.snapshot(), f"the run started without the {late}'s reader: " + sim.log()

    (recorder if late == "recorder" else ctl).read()
    assert sim.wait(timeout=60.0) == 0, sim.log()
    _wait(lambda: recorder.snapshot() and recorder.snapshot()[-1][1] >= DURATION - 1e-9, 10.0,
          "the recorder to get the last state")
    log = sim.log()
    assert "controller found" in log and "state 0 answered" in log, log
    got = ctl.snapshot()
    assert got and got[0][1] == 0.0, f"the controller's first state is t = {got[:1]}: {log}"
    # the recorder (deep, reliable) has every state once, on the 1 ms grid from 0
    rec = recorder.snapshot()
    steps = [round(t / DT) for _, t in rec]
    assert steps == list(range(round(DURATION / DT) + 1)), steps[:10]
    assert all(abs(t - k * DT) < 1e-9 for (_, t), k in zip(rec, steps))
    # the clock started at the answer to state 0: state 1 came after it (same host clock)
    assert ctl.answered_at is not None
    assert rec[1][0] > ctl.answered_at, (rec[:2], ctl.answered_at)


def test_after_a_reset_the_clock_waits_again_for_the_answer_to_state_0(sim_process, peers):
    """``~/reset`` sends state 0 again; the realtime clock restarts only at its answer.

    The race (flake 2 of issue 19, a clean-clone suite): a new controller answered the
    reset's state 0 late, the arm fell out of its velocity bound at t = 43 ms, and the
    controller engaged only when it swung back in, at t = 7.565 s. Order only, no timing:
    state 1 of the new run comes after the (late, on purpose) answer to its state 0.
    """
    recorder = peers("fake_recorder", deep=True)
    # it answers only each run's state 0: a command it sent for a state of the first run
    # that arrived after the reset would be taken for the answer to the new state 0 (a
    # command names no state; seen beside a busy loop: state 1 came 2 ms after state 0)
    ctl = peers("fake_controller", command=True, answer=True, every=False)
    recorder.read()
    ctl.read()
    # both readers matched before state 0 (wait_for_readers, as the launcher asks): the
    # recorder must see each run from its state 0
    sim = sim_process(clock="realtime", duration=1.0, wait_for_controller=60.0, wait_for_readers=2,
                      first_answer_timeout=30.0)
    try:
        _wait(lambda: any(t >= 0.2 for _, t in recorder.snapshot()), 60.0, "0.2 s of the first run")
    except TimeoutError as exc:
        raise AssertionError(f"{exc}: {recorder.snapshot()[:3]}\n{sim.log()}") from exc
    res = ctl.call_reset()
    assert res.success, res.message
    assert sim.wait(timeout=60.0) == 0, sim.log()
    _wait(lambda: len(ctl.answers_to_0) == 2, 10.0, "the answer to the reset's state 0")
    # the recorder's executor may still be taking its queue when the simulator has exited
    _wait(lambda: sum(t == 0.0 for _, t in recorder.snapshot()) == 2
          and recorder.snapshot()[-1][1] >= 1.0 - 1e-9, 10.0, "the recorder to get the last state")
    rec = recorder.snapshot()
    zeros = [i for i, (_, t) in enumerate(rec) if t == 0.0]
    assert len(zeros) == 2, f"state 0 seen {len(zeros)} times: {sim.log()}"
    after = rec[zeros[1]:]
    # the new run is whole on the 1 ms grid, and its state 1 came after the answer to its state 0
    assert [round(t / DT) for _, t in after] == list(range(round(1.0 / DT) + 1)), after[:5]
    assert after[1][0] > ctl.answers_to_0[1], (after[:2], ctl.answers_to_0)
    assert sim.log().count("state 0 answered") == 2, sim.log()
