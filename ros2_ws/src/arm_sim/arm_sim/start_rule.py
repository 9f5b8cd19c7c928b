"""How the simulator starts a run (state 0, sim time 0) without losing it (ROS-free).

1. *Start condition.* Without ``wait_for_start`` the node tries to start at
   once; with it, at the call of ``~/start`` (which answers at once, saying
   whether the run started or waits for the matches below).
2. *Matches.* A message published before its reader has matched the writer is
   lost (``shared/dds/README.md``), and the ROS graph shows endpoints, not
   matches; nor does one node's graph show what another's does (runs were seen
   where, at the launcher's start signal, this node's graph did not show the
   controller at all, or showed the controller's reader but not yet the
   recorder's). So state 0 goes out only once

   - every ``/joint_states`` and ``/clock`` reader and every command writer
     that this node's graph shows has matched this node's endpoints
     (``get_subscription_count()`` / ``get_publisher_count()`` against the
     graph's counts),
   - at least ``wait_for_readers`` JointState readers have matched (the
     launcher passes 2: the controller's and the recorder's), and
   - a *controller* is among them: a node, named in the graph, that both
     publishes commands and reads JointStates.

   A reliable writer that has matched a reader repairs what that reader
   missed while its own side was still matching, so state 0 reaches it.
   After ``wait_for_controller`` s without all that (0: do not wait) the run
   starts anyway, with a warning giving the counts.
3. *First answer (realtime clock).* The realtime clock starts only once the
   controller has answered state 0, or after ``first_answer_timeout`` s
   without an answer (a controller rightly does not answer an initial state
   outside its bounds; 0 starts the clock at once). State 0 is published once:
   stamps stay strictly increasing on the ``k dt`` grid. Without this a
   controller that took its first state late (a depth-1 queue keeps only the
   newest, and a starved process takes it tens of milliseconds late) found an
   arm that had fallen out of its bounds: with the paper's initial state, zero
   torque and the disturbance the arm leaves the velocity bound at t = 43 ms
   and is outside until t = 7.6 s, and the controller does not engage outside
   the bounds (Assumption 1), so a run ended with no control step at all. The
   default 0.25 s is ten times the slowest answer seen on a loaded machine and
   below the controller's ``stale_timeout`` (0.5 s): a controller that
   answered but whose answer was slow to arrive is still engaged when the
   states come (waiting longer, it went stale, and re-engaged on state 1).
   The lockstep clock waits for every answer anyway (``lockstep_timeout``).
   A ``~/reset`` publishes state 0 again and waits for its answer the same way:
   without that, a controller that answered the new state 0 more than 43 ms
   late found the arm outside its bounds again (a clean-clone suite: a new
   controller engaged only at t = 7.565 s after a reset).

:func:`peers_ready` is the rule of step 2 on the counts the node reads from
its graph and its endpoints.
"""

from __future__ import annotations

from ftc_msgs_py import names

__all__ = ["peers_ready", "UNKNOWN_NODE"]

#: rmw's node name of an endpoint not yet described
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def peers_ready(js_readers, cmd_writers, n_clock_readers: int, matched_js: int,
                matched_clock: int, matched_cmd: int, wait_for_readers: int) -> tuple[bool, str]:
    """Whether state 0 may go out (step 2), and a text of the counts.

    ``js_readers``, ``cmd_writers``: ``(namespace, node name)`` of every
    ``/joint_states`` reader and command writer in the graph;
    ``n_clock_readers``: the ``/clock`` readers in the graph; ``matched_*``:
    how many of them this node's endpoints have matched. True when the graph
    shows a controller (a node publishing commands and subscribing
    JointStates) and every reader of ``/joint_states`` (at least
    ``wait_for_readers``) and ``/clock`` and every command writer has matched.
    """
    # an endpoint seen before its node's description shows as _NODE_NAME_UNKNOWN_: a
    # controller is recognised by name only
    commanding = {(ns, n) for ns, n in cmd_writers if n != UNKNOWN_NODE}
    reading = set(js_readers)
    controllers = sorted(f"{ns.rstrip('/')}/{n}" for ns, n in commanding & reading)
    need = max(len(js_readers), wait_for_readers)
    ok = (bool(controllers) and matched_js >= need and matched_clock >= n_clock_readers
          and matched_cmd >= len(cmd_writers))
    text = (f"matched {names.TOPIC_JOINT_STATES} readers {matched_js}/{len(js_readers)} (at "
            f"least {wait_for_readers}), {names.TOPIC_CLOCK} readers "
            f"{matched_clock}/{n_clock_readers}, {names.TOPIC_COMMANDS} writers "
            f"{matched_cmd}/{len(cmd_writers)} (matched/in the graph); controller "
            f"{', '.join(controllers) if controllers else 'none yet'}")
    return ok, text
