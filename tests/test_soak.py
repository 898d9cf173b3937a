"""The soak benchmark's short version (bench/soak.py; the 30 min figures are in docs/benchmarks.md):
30 s of the five-process graph on the wall clock at 200 Hz (the slow-sine fault from 25 s)
loses no recorded sample, keeps the relay's queue within its bound, and grows no node's memory
by 5 % after a 12 s warm-up (the nodes start 1.5-4 s into it)."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'bench'))

from soak import GOAL_RSS_GROWTH, soak  # noqa: E402

pytestmark = pytest.mark.wallclock  # conftest.py: ahead of the CPU of any test beside it


def test_the_wall_clock_graph_loses_nothing_and_leaks_nothing(tmp_path):
    r = soak(30.0, 200.0, 12.0, tmp_path, log=lambda m: None)
    print(f"\nRSS growth after 12 s: { {n: round(v['growth_pct'], 2) for n, v in r['rss'].items()} } %;"
          f" topics {r['topics']}; relay queue max {r['queue_max']}")
    assert all(c == 0 for c in r['return_codes'].values()), r['return_codes']
    for topic, v in r['topics'].items():
        assert v['recorded'] > 0 and v['lost'] == 0, (topic, v)
    assert not any(r['middleware_lost'].values()), r['middleware_lost']
    # the relay holds td x rate samples (0.5 s at 200 Hz) and never had to drop for its bound
    assert 0 < r['queue_max'] <= 0.5 * 200 + 20 and r['relay_dropped_by_bound'] == 0
    assert all(v['growth_pct'] < GOAL_RSS_GROWTH for v in r['rss'].values()), r['rss']
    # the loop itself: no fault before 25 s, so f_hat there is all error (commands acting
    # off the observer's input model read as a fault: 0.12-50 N m in four runs under a CPU
    # hog before the plant took commands on the control grid; 0.010-0.039 N m since, and
    # once 0.32 N m for a second of stalls, 9.6-10.7 s, with the 99th percentile at 0.073)
    assert r['loop']['f_hat_p99_without_fault'] < 0.1, r['loop']
    assert r['loop']['f_hat_max_without_fault'] < 1.0, r['loop']
