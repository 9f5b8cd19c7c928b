"""Real-time scheduling of the threads that carry the 1 kHz loop (ROS-free).

What ros2_control's ``controller_manager`` and the ROS 2 real-time guides do,
for a Python node process (issue 16):

- :func:`set_fifo`: ``SCHED_FIFO`` at a priority for one thread (the calling
  one by default);
- :func:`dds_threads` / :func:`set_threads_fifo`: the same for the Fast DDS
  threads of this process, found by name in ``/proc/self/task/*/comm``
  (``dds.shm.<port>``, ``dds.udp.<port>``, ``dds.ev.<n>``, ``dds.asyn.*``,
  ``dds.shm.wdog``: Fast DDS 2.14 names its threads so). They are set from
  inside the process, after the participant exists, because the priority
  is a ROS parameter (0 = normal scheduling) that a fixed XML profile cannot
  follow, and because under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
  rmw_fastrtps installs its own transports, whose reception threads take no
  XML thread settings (``ftc_msgs_py/fastdds_profiles.xml``);
- :func:`lock_memory`: ``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)``:
  no page the process has touched is evicted (its code and the loop's
  buffers stay resident). ``MCL_ONFAULT`` (Linux 4.4) locks pages as they are
  touched instead of populating every mapping at once: without it, the
  mlockall of a node process populated ~240 MB of thread stacks and malloc
  arenas (RSS 72 -> 310 MB) and took 0.3 s on a loaded machine, between the
  simulator matching the controller and the controller's first answer, so
  the simulator's clock started without it (``first_answer_timeout``) and
  the arm left its bounds. The loop touches its pages in its first steps;
  on a kernel without ``MCL_ONFAULT`` the plain call is made;
- :class:`LoopGc`: the cyclic collector frozen after start-up and disabled
  while the loop runs; :meth:`LoopGc.collect` runs a young-generation
  collection where the caller says (between executor slices, outside any
  callback).

Nothing here raises on a refusal by the OS: every call returns the
:class:`Refusal` (which thread, which call, ``errno``) for the caller to
log, and the process goes on with normal scheduling.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno as _errno
import gc
import os
import threading
from dataclasses import dataclass

__all__ = ["Refusal", "ThreadInfo", "DDS_PREFIX", "MCL_CURRENT", "MCL_FUTURE", "MCL_ONFAULT", "set_fifo",
           "threads", "dds_threads", "set_threads_fifo", "lock_memory", "LoopGc",
           "apply_process", "RealtimeProcess"]

#: the prefix of every thread name Fast DDS 2.14 gives its threads
DDS_PREFIX = "dds."
#: ``<sys/mman.h>`` flags of ``mlockall`` (Linux)
MCL_CURRENT, MCL_FUTURE, MCL_ONFAULT = 1, 2, 4


@dataclass(frozen=True)
class Refusal:
    """The OS refused a call: ``thread`` (name and id), ``call``, ``errno``."""

    thread: str
    call: str
    errno: int

    def __str__(self) -> str:
        name = _errno.errorcode.get(self.errno, str(self.errno))
        return f"{self.call} refused for {self.thread}: {name} ({os.strerror(self.errno)})"


@dataclass(frozen=True)
class ThreadInfo:
    """One thread of this process: id, name (``comm``), policy and priority."""

    tid: int
    name: str
    policy: int
    priority: int


def _label(tid: int, name: str | None = None) -> str:
    if name is None:
        name = _comm(tid) if tid else threading.current_thread().name
    return f"thread {name!r} (tid {tid or threading.get_native_id()})"


def _comm(tid: int) -> str:
    try:
        with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as f:
            return f.read().strip()
    except OSError:
        return "?"


def set_fifo(priority: int, tid: int = 0, *, name: str | None = None) -> Refusal | None:
    """``SCHED_FIFO`` at ``priority`` (1-99) for thread ``tid`` (0: the calling thread).

    ``None`` when applied, else the :class:`Refusal`. ``priority`` 0 does
    nothing (normal scheduling) and returns ``None``. With
    ``SCHED_RESET_ON_FORK``: what the thread creates afterwards (threads,
    processes) starts at normal scheduling.
    """
    if priority <= 0:
        return None
    call = f"sched_setscheduler(SCHED_FIFO, {priority})"
    try:
        # SCHED_RESET_ON_FORK: a thread or process this one creates starts at normal
        # scheduling (a busy child never inherits the real-time priority)
        os.sched_setscheduler(tid, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK,
                              os.sched_param(priority))
    except OSError as exc:
        return Refusal(_label(tid, name), call, exc.errno or _errno.EPERM)
    except AttributeError:          # not Linux: no SCHED_FIFO in os
        return Refusal(_label(tid, name), call, _errno.ENOSYS)
    return None


def threads() -> list[ThreadInfo]:
    """Every thread of this process, from ``/proc/self/task`` (a thread that ended is left out)."""
    out = []
    for entry in os.listdir("/proc/self/task"):
        tid = int(entry)
        try:
            policy = os.sched_getscheduler(tid)
            prio = os.sched_getparam(tid).sched_priority
        except OSError:
            continue
        out.append(ThreadInfo(tid, _comm(tid), policy, prio))
    return out


def dds_threads() -> list[ThreadInfo]:
    """The Fast DDS threads of this process (names starting with :data:`DDS_PREFIX`)."""
    return [t for t in threads() if t.name.startswith(DDS_PREFIX)]


def set_threads_fifo(priority: int, targets) -> tuple[list[ThreadInfo], list[Refusal]]:
    """``SCHED_FIFO`` at ``priority`` for each :class:`ThreadInfo` in ``targets`` not already so.

    Returns (the threads set now, the refusals).
    """
    done, refused = [], []
    for t in targets:
        if priority <= 0 or (t.policy & ~os.SCHED_RESET_ON_FORK == os.SCHED_FIFO
                             and t.priority == priority):
            continue
        r = set_fifo(priority, t.tid, name=t.name)
        (refused if r is not None else done).append(r if r is not None else t)
    return done, refused


def lock_memory() -> Refusal | None:
    """``mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`` (see the module doc); ``None``
    when done, else the :class:`Refusal`."""
    call = "mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)"
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return Refusal("the process", call, _errno.ENOSYS)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) == 0:
        return None
    err = ctypes.get_errno()
    if err == _errno.EINVAL:        # a kernel before 4.4: no MCL_ONFAULT
        call = "mlockall(MCL_CURRENT | MCL_FUTURE)"
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            return None
        err = ctypes.get_errno()
    return Refusal("the process", call, err)


class LoopGc:
    """No cyclic garbage collection inside the loop.

    :meth:`start` (after start-up): one full collection, then
    ``gc.freeze()`` (what start-up built leaves the generations) and
    ``gc.disable()`` (no collection triggered by an allocation inside a
    callback or the stepping thread). :meth:`collect`: one collection of
    generations 0-1 (what the loop's own allocations left), where the caller
    runs it: between executor slices. :meth:`stop`: the collector as it was.
    """

    def __init__(self):
        self._was_enabled = gc.isenabled()
        self.collections = 0

    def start(self) -> None:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()

    def collect(self) -> int:
        self.collections += 1
        return gc.collect(1)

    def stop(self) -> None:
        if self._was_enabled:
            gc.enable()


def apply_process(priority: int) -> tuple[list[str], list[Refusal]]:
    """A node process's real-time set-up, from its executor's thread, after its participant exists.

    ``SCHED_FIFO`` at ``priority`` for the calling thread and every Fast DDS
    thread, memory locked. Returns (what was applied, as text; the
    refusals). ``priority`` 0: nothing (normal scheduling).
    """
    if priority <= 0:
        return [], []
    applied, refused = [], []
    r = set_fifo(priority)
    if r is None:
        applied.append(f"{_label(0)} SCHED_FIFO {priority}")
    else:
        refused.append(r)
    done, bad = set_threads_fifo(priority, dds_threads())
    applied += [f"{_label(t.tid, t.name)} SCHED_FIFO {priority}" for t in done]
    refused += bad
    r = lock_memory()
    if r is None:
        applied.append("memory locked (mlockall MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)")
    else:
        refused.append(r)
    return applied, refused


class RealtimeProcess:
    """:func:`apply_process` once, then, between executor slices, :meth:`tick`.

    ``tick``: the young generations collected (:class:`LoopGc`, when
    ``gc_control``), and the Fast DDS threads set again when the process's
    thread count changed (a transport thread started after a match).
    ``log_info`` / ``log_warning``: one text each.
    """

    def __init__(self, priority: int, log_info, log_warning, *, gc_control: bool = True):
        self.priority = int(priority)
        self._info, self._warn = log_info, log_warning
        self.gc = LoopGc() if gc_control else None
        self._count = 0
        self.refusals: list[Refusal] = []

    def start(self) -> None:
        """The scheduling and memory set-up (``priority`` > 0), then the collector frozen."""
        if self.priority > 0:
            applied, refused = apply_process(self.priority)
            self._report(applied, refused)
            self._count = _thread_count()
        else:
            self._info("realtime_priority 0: normal scheduling")
        if self.gc is not None:
            self.gc.start()

    def tick(self) -> None:
        if self.gc is not None:
            self.gc.collect()
        if self.priority > 0:
            n = _thread_count()
            if n != self._count:
                self._count = n
                done, refused = set_threads_fifo(self.priority, dds_threads())
                self._report([f"{_label(t.tid, t.name)} SCHED_FIFO {self.priority}" for t in done],
                             refused)

    def stop(self) -> None:
        if self.gc is not None:
            self.gc.stop()

    def _report(self, applied, refused) -> None:
        if applied:
            self._info("realtime: " + "; ".join(applied))
        for r in refused:
            self.refusals.append(r)
            self._warn(f"realtime_priority {self.priority}: {r}; normal scheduling")


def _thread_count() -> int:
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return 0
