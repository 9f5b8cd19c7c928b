"""Messages of every recorded type, serialised by rclpy, for the bag tests."""

from __future__ import annotations

import numpy as np

from ftc_msgs_py import names, qos
from ftc_msgs_py.convert import fill_command, fill_joint_state, make_command, make_joint_state
from ftc_msgs_py.layouts import DIAGNOSTICS


def serialized_messages(n: int, t0_ns: int = 1_700_000_000_000_000_000):
    """``[(topic, cdr bytes, log_time_ns, python message)]`` over ``n`` 1 ms steps."""
    from rclpy.serialization import serialize_message
    from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, String

    out = []
    js = make_joint_state(names.JOINTS)
    cmd = make_command(len(names.JOINTS))
    layout = DIAGNOSTICS.to_msg_layout()
    rng = np.random.default_rng(7)
    for k in range(n):
        t = k * 1e-3
        log = t0_ns + k * 1_000_000
        q, dq, tau = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        fill_joint_state(js, t, q, dq, tau)
        out.append((names.TOPIC_JOINT_STATES, serialize_message(js), log, ("js", t, q, dq, tau)))
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        out.append((names.TOPIC_CLOCK, serialize_message(clock), log + 10, ("clock", t)))
        fill_command(cmd, tau)
        out.append((names.TOPIC_COMMANDS, serialize_message(cmd), log + 300_000, ("cmd", tau)))
        values = {"t": t, "q": q, "dq": dq, "tau": tau, "flags": 1.0}
        diag = Float64MultiArray(layout=layout, data=DIAGNOSTICS.pack(values).tolist())
        out.append((names.TOPIC_DIAGNOSTICS, serialize_message(diag), log + 310_000, ("diag", values)))
        if k % 500 == 0:
            text = '{"steps": %d}' % k
            out.append((names.TOPIC_SIM_STATS, serialize_message(String(data=text)), log + 20, ("s", text)))
            out.append((names.TOPIC_CONTROLLER_STATS, serialize_message(String(data=text)), log + 30,
                        ("s", text)))
            event = ParameterEvent(node="/ftc_controller")
            event.stamp.sec = k
            event.changed_parameters = [Parameter(name="k2", value=ParameterValue(type=3, double_value=0.5 * k))]
            out.append((names.TOPIC_PARAMETER_EVENTS, serialize_message(event), log + 40, ("pe", 0.5 * k)))
    return out


def write_bag(path, messages, **kw):
    from ftc_tools.bag_writer import BagWriter

    w = BagWriter(path, **kw)
    for topic in names.RECORDED_TOPICS:
        w.add_topic(topic, names.TOPIC_TYPES[topic], qos.bag_qos_dicts(topic))
    for topic, data, log, _ in messages:
        w.write(topic, data, log)
    return w
