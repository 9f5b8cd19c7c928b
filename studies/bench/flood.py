"""The load of the recorder throughput measurement: the system's messages at rising rates.

``python -m studies.bench.flood --rates 1000,2000,4000 --seconds 2 [--gap 1]``

Per tick it publishes what the running system publishes per control step,
with the system's types and QoS: ``/clock``, ``/joint_states``,
``/effort_controller/commands`` and ``/ftc_controller/diagnostics`` (the
full labelled layout), so 4 messages per tick. Phase ``i`` (1-based) runs
``--seconds`` at ``rates[i-1]`` ticks per second on absolute deadlines,
then rests ``--gap`` seconds for the recorder to drain. Every message says
which phase and tick it is (JointState ``position = [phase, k]``, stamp
``phase`` s; Clock ``sec = phase``, ``nanosec = k``; both arrays
``data[0:2] = [phase, k]``), so a bag can be counted per phase. It waits
until every publisher has ``--subscribers`` matched subscriptions first.
Prints one JSON line: ``{"phases": [{"phase", "rate_hz", "ticks", "seconds",
"achieved_hz"}]}``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

__all__ = ["TOPICS", "main", "phase_of"]

#: what the system publishes per control step
TOPICS = ("/clock", "/joint_states", "/effort_controller/commands", "/ftc_controller/diagnostics")


def phase_of(topic: str, data) -> "tuple":
    """``(phase, k)`` arrays of a topic's ``bag_reader.TopicData``."""
    import numpy as np

    if topic == "/joint_states":
        p = data.fields["position"]
        return p[:, 0].astype(int), p[:, 1].astype(int)
    if topic == "/clock":
        s = data.fields["stamp"]
        sec = np.floor(s + 1e-12)
        return sec.astype(int), np.rint((s - sec) * 1e9).astype(int)
    d = data.fields["data"]
    return d[:, 0].astype(int), d[:, 1].astype(int)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m studies.bench.flood",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--rates", default="1000,2000,4000", help="ticks per second of each phase")
    ap.add_argument("--seconds", type=float, default=2.0, help="length of each phase")
    ap.add_argument("--gap", type=float, default=1.0, help="rest between phases [s]")
    ap.add_argument("--subscribers", type=int, default=1,
                    help="matched subscriptions each publisher waits for first (default %(default)s)")
    ap.add_argument("--match-timeout", type=float, default=60.0,
                    help="seconds to wait for them (default %(default)s)")
    a = ap.parse_args(argv)
    rates = [float(r) for r in a.rates.split(",") if r.strip()]

    from ftc_msgs_py import dds, names, qos
    from ftc_msgs_py.convert import fill_joint_state, make_joint_state
    from ftc_msgs_py.layouts import DIAGNOSTICS
    from .pingpong import wait_until

    dds.ensure_local_dds()
    import rclpy
    from rclpy.duration import Duration
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    rclpy.init()
    node = rclpy.create_node("ftc_bench_flood", start_parameter_services=False)
    types = {"/clock": Clock, "/joint_states": JointState,
             "/effort_controller/commands": Float64MultiArray,
             "/ftc_controller/diagnostics": Float64MultiArray}
    pubs = {t: node.create_publisher(types[t], t, qos.profile(t)) for t in TOPICS}
    t0 = time.monotonic()
    while any(p.get_subscription_count() < a.subscribers for p in pubs.values()):
        if time.monotonic() - t0 > a.match_timeout:
            print(json.dumps({"error": f"no subscriber matched in {a.match_timeout:g} s"}), flush=True)
            return 1
        time.sleep(0.01)
    time.sleep(0.5)
    js = make_joint_state(names.JOINTS)
    clock = Clock()
    cmd = Float64MultiArray()
    diag = Float64MultiArray(layout=DIAGNOSTICS.to_msg_layout())
    diag_data = [0.1] * DIAGNOSTICS.size
    p_clock, p_js = pubs["/clock"], pubs["/joint_states"]
    p_cmd, p_diag = pubs["/effort_controller/commands"], pubs["/ftc_controller/diagnostics"]
    phases = []
    for i, rate in enumerate(rates, start=1):
        n = int(round(rate * a.seconds))
        period = 1.0 / rate
        start = time.perf_counter()
        for k in range(n):
            wait_until(start + k * period)
            clock.clock.sec, clock.clock.nanosec = i, k
            p_clock.publish(clock)
            fill_joint_state(js, float(i), [float(i), float(k)], [0.0, 0.0], [0.0, 0.0])
            p_js.publish(js)
            cmd.data = [float(i), float(k)]
            p_cmd.publish(cmd)
            diag_data[0], diag_data[1] = float(i), float(k)
            diag.data = diag_data
            p_diag.publish(diag)
        took = time.perf_counter() - start
        phases.append({"phase": i, "rate_hz": rate, "ticks": n, "seconds": round(took, 4),
                       "achieved_hz": round(n / took, 1) if took > 0 else None})
        time.sleep(a.gap)
    for p in pubs.values():
        p.wait_for_all_acked(Duration(seconds=5.0))
    print(json.dumps({"phases": phases, "topics": list(TOPICS)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    from studies._entry import enter_venv

    enter_venv()
    sys.exit(main())
