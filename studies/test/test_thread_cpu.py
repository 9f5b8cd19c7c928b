"""studies.bench.thread_cpu: per-thread CPU from /proc, and one real closed loop."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time

import pytest

from studies.bench import thread_cpu


def test_thread_ticks_sees_a_busy_thread_of_this_process():
    stop = threading.Event()

    def burn():
        while not stop.is_set():
            sum(range(1000))

    t = threading.Thread(target=burn)
    t.start()
    try:
        before = thread_cpu.thread_ticks(os.getpid())
        time.sleep(0.5)
        after = thread_cpu.thread_ticks(os.getpid())
    finally:
        stop.set()
        t.join()
    assert os.getpid() in after                       # the main thread: tid == pid
    tid = t.native_id
    assert tid in before and tid in after
    assert after[tid][1] - before[tid][1] >= 10       # >= 0.1 s of CPU at 100 ticks/s


def test_shares_group_fast_dds_threads_by_kind_and_name_the_main_thread():
    tick = os.sysconf("SC_CLK_TCK")
    before = {100: ("python", 0), 101: ("dds.shm.1", 0), 102: ("dds.shm.2", 0), 103: ("dds.ev.0", 0)}
    after = {100: ("python", tick // 2), 101: ("dds.shm.1", tick // 10), 102: ("dds.shm.2", tick // 10),
             103: ("dds.ev.0", 0), 104: ("python", tick // 5)}     # a thread started in between
    s = thread_cpu._shares(before, after, wall=1.0)
    assert s["threads"] == {"main": 50.0, "dds.shm": 20.0, "python": 20.0, "dds.ev": 0.0}
    assert s["total"] == 90.0


@pytest.mark.ros
def test_one_closed_loop_reports_both_nodes_per_thread(ros_env, tmp_path):
    out = tmp_path / "cpu.json"
    proc = subprocess.run([sys.executable, "-m", "studies.bench.thread_cpu", "--runs", "1",
                           "--seconds", "2", "--json", str(out)],
                          env=ros_env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r = json.loads(out.read_text())["runs"]["A"][0]
    for node in ("ftc_controller", "arm_sim"):
        assert "main" in r[node]["threads"] and r[node]["total"] > 1.0, r
    assert any(k.startswith("dds.") for k in r["ftc_controller"]["threads"]), r
    assert r["rate_hz"] > 500 and r["latency_us"]["p50"] is not None, r
