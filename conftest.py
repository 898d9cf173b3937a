"""Suite-wide set-up: a ROS domain of each pytest-xdist worker's own, and the `wallclock` tests
run alone.

A `wallclock` test claims something about the graph's behaviour on the wall clock (deaths seen
within a lease, tracking while a topic is flooded, a cut link restored): a second worker busy
beside it would take the CPU its processes are timed against. Every test holds a shared lock
on the suite's lock file while it runs (setup, call and teardown); a `wallclock` test holds it
exclusively, so the other worker waits between two tests until it is done. A gate lock taken
before the run lock keeps a waiting `wallclock` test from being starved by a worker that
starts test after test. Without xdist the locks are taken but never contended.
"""
from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path

import pytest

_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')  # 'gw0', 'gw1', ... under xdist
if _WORKER.startswith('gw'):
    # test.sh picks the base domain with room above it for its workers (<= 101: above, the
    # DDS ports fall in Linux's ephemeral range)
    os.environ['ROS_DOMAIN_ID'] = str(int(os.environ.get('ROS_DOMAIN_ID', '0')) + 1
                                      + int(_WORKER[2:]))


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'wallclock: timed against the wall clock; runs with no other test beside it')
    config.addinivalue_line(
        'markers', 'graph: runs nodes in processes of their own (every test under tests/ and '
        'those that start NodeProcess or ftc-run); ./test.sh --quick leaves them out')
    config.addinivalue_line(
        'markers', 'slow: a pure test of more than ~5 s of CPU (a long simulation, a bisection '
        'of LMI solves); ./test.sh --quick leaves them out')


_GRAPH_MODULES = {'test_hosts.py'}  # package tests that start processes of nodes
_PURE_SYSTEM_MODULES = {'test_docs.py'}  # tests/ modules that start none


def pytest_collection_modifyitems(config, items):
    system = Path(config.rootpath) / 'tests'
    for item in items:
        path = Path(item.path)
        if (system in path.parents and path.name not in _PURE_SYSTEM_MODULES) \
                or path.name in _GRAPH_MODULES \
                or item.get_closest_marker('wallclock'):
            item.add_marker(pytest.mark.graph)


def _lock_dir(config) -> Path:
    # the xdist controller and its workers share the run's basetemp parent
    base = os.environ.get('FTC_TEST_LOCK_DIR')
    if base:
        return Path(base)
    return Path(config.rootpath) / '.pytest_locks'


@contextmanager
def _flock(path: Path, mode: int):
    with open(path, 'a+') as f:
        fcntl.flock(f, mode)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not _WORKER:  # one process: nothing runs beside anything
        yield
        return
    d = _lock_dir(item.config)
    d.mkdir(parents=True, exist_ok=True)
    exclusive = item.get_closest_marker('wallclock') is not None
    gate, run = d / 'gate', d / 'run'
    if exclusive:
        with _flock(gate, fcntl.LOCK_EX), _flock(run, fcntl.LOCK_EX):
            yield
    else:
        with _flock(gate, fcntl.LOCK_SH):
            pass  # a wallclock test waiting or running holds the gate: wait for it
        with _flock(run, fcntl.LOCK_SH):
            yield
