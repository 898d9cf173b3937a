"""A node's stop: its input read to the end (drain) and a stage of processes stopped side by
side (stop_processes)."""
from __future__ import annotations

import subprocess
import sys
import time

from hypothesis import given, settings, strategies as st

from ftc_common.processes import stop_processes
from ftc_common.spin import drain


class _Input:
    """An executor whose spin_once takes one queued message (and waits its timeout when none
    is queued); `arrivals` more come in, one per spin, while `live`."""

    def __init__(self, queued: int, live: bool = False) -> None:
        self.queued, self.live, self.taken, self.spins = queued, live, 0, 0

    def spin_once(self, timeout_sec: float) -> None:
        self.spins += 1
        if self.live:
            self.queued += 1
        if self.queued:
            self.queued -= 1
            self.taken += 1
        else:
            time.sleep(timeout_sec)


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 300))
def test_drain_reads_every_queued_message(queued):
    ex = _Input(queued)
    drain(ex, lambda: ex.taken, quiet=0.02, limit=30.0)
    assert ex.taken == queued and ex.queued == 0


def test_drain_of_a_live_input_ends_at_its_limit():
    ex = _Input(0, live=True)
    start = time.monotonic()
    drain(ex, lambda: ex.taken, quiet=0.02, limit=0.2)
    assert 0.2 <= time.monotonic() - start < 5.0 and ex.taken == ex.spins


_IGNORE_SIGINT = 'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); ' \
                 'print("ready", flush=True); time.sleep(60)'
_EXIT_ON_SIGINT = 'import signal, sys, time; ' \
                  'signal.signal(signal.SIGINT, lambda *a: sys.exit(3)); ' \
                  'print("ready", flush=True); time.sleep(60)'


def _start(code: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == 'ready'  # its handler is in place
    return proc


def test_a_stage_is_stopped_side_by_side_and_the_late_one_killed():
    done = subprocess.Popen([sys.executable, '-c', 'pass'])
    done.wait()
    procs = [_start(_EXIT_ON_SIGINT), done, _start(_IGNORE_SIGINT), _start(_EXIT_ON_SIGINT)]
    start = time.monotonic()
    codes = stop_processes(procs, timeout=1.0)
    # one deadline for the stage: the SIGINT-deaf one is killed once, 1 s after the signals
    assert codes == [3, 0, -9, 3]
    assert time.monotonic() - start < 5.0
