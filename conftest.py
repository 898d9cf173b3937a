"""Suite-wide set-up: a ROS domain of each pytest-xdist worker's own, and the `wallclock` tests
run one at a time, ahead of the CPU of the others.

A `wallclock` test claims something about the graph's behaviour on the wall clock (deaths seen
within a lease, tracking while a topic is flooded, a cut link restored): a second worker busy
beside it must not take the CPU its processes are timed against. Where this process may raise
its priority (root or CAP_SYS_NICE, as on the machines the suite runs on), a `wallclock` test
runs at the nice value `ftc-run --wall-clock` gives the control path (CONTROL_PATH_NICE) and
so do the processes it starts, while the other worker goes on beside it at nice 0: the
scheduler gives the timed processes whatever they ask for first, and the rest of the suite the
remainder. The `wallclock` tests are also one unit of work for pytest-xdist (--dist loadfile),
handed out first, so one worker runs them in sequence while the other takes the modules.

The fault-injection tests (_ALONE_MODULES) run without a graph beside them in any case: the
other worker goes on with pure tests only, at BESIDE_ALONE_NICE, and its graph tests wait.
Every `wallclock` test runs alone where the priority may not be raised: every test holds a
shared lock on the suite's lock file while it runs (setup, call and teardown) and a `wallclock`
test holds it exclusively, so the other worker waits between two tests until it is done. A
gate lock taken before the run lock keeps a waiting `wallclock` test from being starved by a
worker that starts test after test. Without xdist the locks are taken but never contended.
"""
from __future__ import annotations

import fcntl
import json
import os
import time
from contextlib import contextmanager
from pathlib import Path

import pytest
from hypothesis import settings

# The property tests draw the same examples every run (the suite is a gate: an example never
# drawn before must not turn it red unseen); FTC_HYPOTHESIS=explore draws new ones each run.
settings.register_profile('suite', derandomize=True, database=None)
settings.register_profile('explore', derandomize=False)
settings.load_profile('explore' if os.environ.get('FTC_HYPOTHESIS') == 'explore' else 'suite')

_WORKER = os.environ.get('PYTEST_XDIST_WORKER', '')  # 'gw0', 'gw1', ... under xdist
if _WORKER.startswith('gw'):
    # test.sh picks the base domain with room above it for its workers (<= 101: above, the
    # DDS ports fall in Linux's ephemeral range)
    os.environ['ROS_DOMAIN_ID'] = str(int(os.environ.get('ROS_DOMAIN_ID', '0')) + 1
                                      + int(_WORKER[2:]))


def pytest_configure(config):
    config.addinivalue_line(
        'markers', 'wallclock: timed against the wall clock; runs ahead of the CPU of any test '
        'beside it, or alone')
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
    if _WORKER.startswith('gw'):
        # the order xdist hands the units out in (test.sh: --no-loadscope-reorder): the
        # wallclock unit first (what runs alone at its head), then the long pure simulations,
        # the graphs and the rest, so that the short ones fill the end of the run on both
        # workers
        items.sort(key=_cost_rank)
        if _WORKER == 'gw0':
            _write_wallclock_ids(config, [i.nodeid for i in items if _is_wallclock(i)])


def _is_wallclock(item) -> bool:
    return item.get_closest_marker('wallclock') is not None


def _cost_rank(item) -> tuple[int, int]:
    # within the wallclock unit, the modules that run alone first: the other worker is then on
    # the long pure modules, which go on beside them (_protocol), rather than on a graph that
    # would wait
    if _is_wallclock(item):
        return 0, 0 if _runs_alone(item) else 1
    if item.get_closest_marker('graph'):
        return 2, 0
    return (1 if item.get_closest_marker('slow') else 3), 0


def _lock_dir(config) -> Path:
    # the xdist controller and its workers share the run's basetemp parent
    base = os.environ.get('FTC_TEST_LOCK_DIR')
    if base:
        return Path(base)
    return Path(config.rootpath) / '.pytest_locks'


def _wallclock_ids_file(config) -> Path:
    return _lock_dir(config) / 'wallclock_nodeids.json'


def _write_wallclock_ids(config, nodeids: list[str]) -> None:
    path = _wallclock_ids_file(config)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f'.{os.getpid()}.tmp')
    tmp.write_text(json.dumps(nodeids))
    tmp.replace(path)


def pytest_xdist_make_scheduler(config, log):
    """--dist loadfile with the `wallclock` tests as one unit of their own: the collection the
    workers report holds node ids only, so worker gw0 writes the ids of the marked ones where
    this controller reads them once every worker has collected (before the first unit goes
    out)."""
    if config.getoption('dist') != 'loadfile':
        return None
    from xdist.scheduler import LoadFileScheduling

    class WallclockUnitScheduling(LoadFileScheduling):
        _wallclock: frozenset[str] | None = None

        def _split_scope(self, nodeid: str) -> str:
            if self._wallclock is None:
                path = _wallclock_ids_file(config)
                self._wallclock = frozenset(json.loads(path.read_text())) \
                    if path.exists() else frozenset()
            if nodeid in self._wallclock:
                return 'wallclock'
            return super()._split_scope(nodeid)

    return WallclockUnitScheduling(config, log)


def _may_raise_priority() -> bool:
    """Whether this process may lower its nice value to CONTROL_PATH_NICE (and back)."""
    from ftc_bringup.system import CONTROL_PATH_NICE
    before = os.getpriority(os.PRIO_PROCESS, 0)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, CONTROL_PATH_NICE)
    except OSError:
        return False
    os.setpriority(os.PRIO_PROCESS, 0, before)
    return True


@contextmanager
def _flock(path: Path, mode: int):
    with open(path, 'a+') as f:
        fcntl.flock(f, mode)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _try_flock(path: Path, mode: int) -> bool:
    """Whether the lock could be taken at once (it is released again)."""
    with open(path, 'a+') as f:
        try:
            fcntl.flock(f, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        fcntl.flock(f, fcntl.LOCK_UN)
        return True


@contextmanager
def _nice(value: int):
    # Linux nice values are per thread: this one's, inherited by the threads and processes
    # the test starts from it
    before = os.getpriority(os.PRIO_PROCESS, 0)
    os.setpriority(os.PRIO_PROCESS, 0, value)
    try:
        yield
    finally:
        os.setpriority(os.PRIO_PROCESS, 0, before)


_PRIORITY = None  # whether _may_raise_priority(), asked once per worker
# wall-clock tests that run alone even where the priority can be raised: the fault-injection
# graph (five nodes, a flooder, kills and restarts) lost its timing beside another worker under
# a CPU hog at nice -10 too. Beside them only pure tests (no graph) go on, at BESIDE_ALONE_NICE:
# the scheduler gives them what the timed processes leave (a weight of 15 against their 9548)
_ALONE_MODULES = {'tests/test_fault_injection.py'}
BESIDE_ALONE_NICE = 19


def _runs_alone(item) -> bool:
    return _is_wallclock(item) and bool(_ALONE_MODULES.intersection(item.nodeid.split('::')[:1]))


def _may_run_beside_alone(item) -> bool:
    return item.get_closest_marker('graph') is None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    # FTC_TEST_TIMELINE=FILE: one line per test (worker, start, end [s since the epoch], id),
    # to see where the workers wait
    timeline = os.environ.get('FTC_TEST_TIMELINE')
    start = time.time()
    yield from _protocol(item)
    if timeline:
        with open(timeline, 'a') as f:
            f.write(f'{_WORKER or "-"} {start:.3f} {time.time():.3f} {item.nodeid}\n')


def _protocol(item):
    global _PRIORITY
    if not _WORKER:  # one process: nothing runs beside anything
        yield
        return
    d = _lock_dir(item.config)
    d.mkdir(parents=True, exist_ok=True)
    exclusive = _is_wallclock(item)
    if _PRIORITY is None:
        _PRIORITY = _may_raise_priority()
    gate, run, wallclock = d / 'gate', d / 'run', d / 'wallclock'
    alone = _runs_alone(item)
    if _PRIORITY and not alone:
        if exclusive:
            from ftc_bringup.system import CONTROL_PATH_NICE
            with _flock(wallclock, fcntl.LOCK_EX), _nice(CONTROL_PATH_NICE):
                yield
        elif _may_run_beside_alone(item) and not _try_flock(gate, fcntl.LOCK_SH):
            # a test that runs alone holds the gate (waiting for the run lock or running):
            # this one goes on without the run lock, at the lowest priority
            with _nice(BESIDE_ALONE_NICE):
                yield
        else:
            with _flock(gate, fcntl.LOCK_SH):
                pass  # a test that runs alone waiting or running holds the gate
            with _flock(run, fcntl.LOCK_SH):
                yield
    elif exclusive:
        with _flock(gate, fcntl.LOCK_EX), _flock(run, fcntl.LOCK_EX):
            yield
    else:
        with _flock(gate, fcntl.LOCK_SH):
            pass  # a wallclock test waiting or running holds the gate: wait for it
        with _flock(run, fcntl.LOCK_SH):
            yield
