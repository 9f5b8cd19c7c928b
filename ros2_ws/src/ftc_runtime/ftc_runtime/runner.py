"""``run_node``: the one ``main`` of every node process (controller, simulator, recorder, player).

What each node's ``main`` used to write for itself, once:

1. the DDS environment kept on loopback (``ftc_msgs_py.dds.ensure_local_dds``)
   and rclpy started in a context of its own, with rclpy's signal handlers
   off (``ftc_msgs_py.startup.init_or_exit``: a bad ``--ros-args`` is one
   line and exit code 2);
2. SIGINT and SIGTERM set a :class:`Stop` (its ``reason`` is the signal's
   name): the node ends in order, its final statistics still go out;
3. the node built by the caller's ``build(context, stop)``: a
   :class:`NodeApp` (anything with its methods), or an ``int``, the exit
   code of a refused start whose reason ``build`` has already reported;
4. the node's ``rclpy`` node driven by an ``EventsExecutor`` in this (the
   main) thread, in timed slices of ``spin_until_future_complete`` (rclpy
   7.1.6, ``shared/dds/README.md``: ``spin()`` and ``spin_once()`` without a
   timeout do not fire timers reliably, burn a core and do not return on
   SIGTERM; ``set_result`` from another thread deadlocks the executor). A
   signal handler only sets :class:`Stop`; when a slice is longer than
   :data:`STOP_POLL_S`, a timer on the executor's own thread (steady clock:
   it runs under ``use_sim_time`` too) completes the slice's future, so the
   loop ends within about that long. With ``app.realtime_priority`` > 0
   (the node's ``realtime_priority`` parameter) this thread and the Fast DDS
   threads run SCHED_FIFO at that priority and memory is locked
   (``ftc_runtime.realtime``; a refusal by the OS is logged, never fatal),
   and the cyclic collector runs only between slices. Between slices
   ``app.tick()`` runs;
   after the stop, ``app.drain(spin)`` may keep receiving (the recorder);
   a node without ``node`` but with ``run()`` (the player) runs that instead;
5. the end: ``app.finish()`` (publish, log, write the final statistics;
   its return value, if an ``int``, is the exit code), then one bounded
   wait until every reliable reader has acknowledged what
   ``app.reliable_publishers()`` published (``ftc_msgs_py.qos.wait_for_acks``:
   a starved recorder catches up from this process's history, which dies
   with it), ``app.destroy()``, the context shut down, the previous signal
   handlers back.

Exit codes: what ``build`` returned for a refused start (2 for bad
parameters, by the project's convention), ``app.finish()``'s int, 1 when
the executor raised, 0 otherwise.
"""

from __future__ import annotations

import signal
import sys
import threading

__all__ = ["NodeApp", "Stop", "run_node", "STOP_POLL_S"]

#: the period of the stop poller (the longest a signal waits before a long slice ends)
STOP_POLL_S = 0.05
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Stop(threading.Event):
    """The process should end: set by SIGINT/SIGTERM or by the node itself (a run's end)."""

    def __init__(self):
        super().__init__()
        #: why: the signal's name (``SIGINT``, ``SIGTERM``) or the text given to :meth:`request`
        self.reason: str | None = None

    def request(self, reason: str) -> None:
        """Set, keeping the first reason."""
        if self.reason is None:
            self.reason = reason
        self.set()


class NodeApp:
    """What :func:`run_node` drives (the defaults do nothing); see the module doc.

    ``node`` is the ``rclpy`` node the executor spins, or ``None`` for an app
    that defines ``run()`` and blocks in it until done or stopped.
    """

    node = None
    #: SCHED_FIFO priority of the executor's thread and the Fast DDS threads (the node's
    #: ``realtime_priority`` parameter; 0: normal scheduling): ``ftc_runtime.realtime``
    realtime_priority = 0

    def start(self, stop: Stop) -> None:
        """Once, before the first executor slice."""

    def tick(self) -> None:
        """Between executor slices (the executor's thread)."""

    def drain(self, spin) -> None:
        """After the stop, before :meth:`finish`: ``spin(seconds)`` runs one more slice."""

    def finish(self) -> int | None:
        """Publish, log and keep the final statistics; an ``int`` is the exit code."""
        return None

    def reliable_publishers(self) -> dict:
        """``{topic: Publisher}`` whose reliable readers the process waits for at the end."""
        return {}

    def destroy(self) -> None:
        if self.node is not None:
            self.node.destroy_node()


def run_node(name: str, build, *, args=None, slice_s: float = STOP_POLL_S,
             freeze_gc: bool = False) -> int:
    """Run one node process to its end; the exit code (see the module doc).

    ``name``: the node's name (messages, logger). ``build(context, stop)``
    -> :class:`NodeApp` or ``int``. ``args``: the command line for rclpy
    (``None``: ``sys.argv``). ``slice_s``: seconds per executor call (one
    C++ call per slice, not one per message). ``freeze_gc``: move what the
    start-up built out of the cyclic collector's generations and keep the
    collector out of the loop (``ftc_runtime.realtime.LoopGc``: disabled,
    generations 0-1 collected between slices); a node with
    ``realtime_priority`` > 0 gets that too, and SCHED_FIFO for the
    executor's thread and the Fast DDS threads, memory locked (refusals by
    the OS logged, never fatal).
    """
    from ftc_msgs_py import qos
    from ftc_msgs_py.dds import ensure_local_dds
    from ftc_msgs_py.startup import init_or_exit

    ensure_local_dds()
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    init_or_exit(name, args if args is not None else sys.argv, context=context,
                 signal_handler_options=SignalHandlerOptions.NO)
    stop = Stop()
    old = {s: signal.signal(s, lambda signum, _f: stop.request(signal.Signals(signum).name))
           for s in _SIGNALS}
    logger = rclpy.logging.get_logger(name)
    app = executor = None
    code = 0
    try:
        app = build(context, stop)
        if isinstance(app, int):
            code, app = app, None
        elif app.node is None:
            code = app.run() or 0
        else:
            from rclpy.experimental import EventsExecutor

            executor = EventsExecutor(context=context)
            _spin(app, executor, context, stop, slice_s, freeze_gc, logger)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except _ExecutorFailed as exc:
        logger.error(f"executor failed: {exc.__cause__!r}")
        code = 1
    finally:
        if app is not None:
            code = _finish(app, stop, logger, qos) or code
        if executor is not None:
            executor.shutdown()
        if app is not None:
            app.destroy()
        context.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)
    return code


class _ExecutorFailed(RuntimeError):
    pass


def _spin(app, executor, context, stop: Stop, slice_s: float, freeze_gc: bool, logger) -> None:
    from rclpy.clock import Clock, ClockType
    from rclpy.task import Future

    from .realtime import RealtimeProcess

    executor.add_node(app.node)
    current = {"future": None}
    if slice_s > STOP_POLL_S:
        def poll_stop():
            fut = current["future"]
            if stop.is_set() and fut is not None and not fut.done():
                fut.set_result(stop.reason)

        app.node.create_timer(STOP_POLL_S, poll_stop,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
    prio = int(getattr(app, "realtime_priority", 0) or 0)
    rt = RealtimeProcess(prio, logger.info, logger.warning, gc_control=freeze_gc or prio > 0)
    rt.start()
    app.start(stop)

    def spin(seconds: float) -> None:
        current["future"] = Future()
        executor.spin_until_future_complete(current["future"], timeout_sec=seconds)

    try:
        while not stop.is_set() and context.ok():
            spin(slice_s)
            rt.tick()
            app.tick()
        rt.stop()
        if context.ok():
            app.drain(spin)
    except (KeyboardInterrupt, ExternalShutdownException):
        raise
    except Exception as exc:  # logged by run_node, then a clean shutdown
        raise _ExecutorFailed() from exc


def _finish(app, stop: Stop, logger, qos) -> int | None:
    if stop.reason in ("SIGINT", "SIGTERM"):
        logger.info(f"{stop.reason}: stopping")
    code = None
    try:
        code = app.finish()
        late = qos.wait_for_acks(app.reliable_publishers())
        if late:
            logger.warning(qos.unacked_text(late))
    except Exception as exc:  # noqa: BLE001 - the context may already be gone; shut down anyway
        logger.error(f"finishing: {exc!r}")
    return code if isinstance(code, int) else None
