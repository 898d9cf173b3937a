"""Fault injection into a running wall-clock graph (five real node processes over DDS): every
node SIGKILLed in turn and started again, as `ftc-run --respawn` does, with what the others
must do about it; and floods of bad messages on every input topic.

The loop (tests/_wallgraph.py): fault case 1 (13.5 N m from plant time 0.5 s on), PDSMC
compensating the certified observer's estimate, 100 Hz, the relay in the path with td = 0.
Undisturbed, its tracking error is below 0.01 rad after 2 s (the reference simulation: 0.008 rad). Not the delayed loop
with the predictor: on the wall clock that one amplifies every stall of this machine (a late
command is a prediction error; see docs/benchmarks.md, the wall-clock graph), and what is measured
here is the recovery from deaths.

Re-convergence is timed from when the restarted node is back, i.e. when the node that reads
it sees its writer alive again: a Python node takes 1.5-4 s here to import and build its
runtime, which the test reports beside it."""
from __future__ import annotations

import math
import signal
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))  # pytest.ini: --import-mode=importlib
import _wallgraph as wg  # noqa: E402
from ftc_analysis.bagdata import read_run
from ftc_bringup.bag import recover
from ftc_bringup.runner import Graph
from manip_model import SinusoidalTrajectory
from manip_plant.faults import fault_case

pytestmark = pytest.mark.wallclock  # conftest.py: with nothing beside it (_ALONE_MODULES)

CONVERGED = 0.05      # [rad]: the loop is back on the trajectory,
HOLD = 1.0            # [s] on end
GAP = 0.1             # [s] between samples (10 at 100 Hz) that breaks a hold
RECONVERGE = 5.0      # [s] after a restart
MIN_WINDOW = HOLD + 1.0  # [s]: the shortest window a recovery or a calm is judged in
# [s] after the observer's: it starts again from f_hat = 0 while the fault is on; the
# controller blends it in from the held estimate (estimate_takeover_time), and the loop
# re-converged 0.0 s after it unloaded, 6.0 s once under a hog (before the blend)
RECONVERGE_AFTER = {'fault_observer': 8.0}
LIVELINESS = 1.0      # [s]: a death is visible to the others within this
SLACK = 0.02          # [s] beyond command_timeout for the timeout policy to engage
RECORDER_FLUSHED = 3.0  # [s] before its SIGKILL, the newest sample the recovered bag holds
# the order of the deaths: the observer's first, so that its return is judged with the fault on
# over a whole window (the fault, case 1 from plant time 0.5 s, ends at 30.5 s, which falls in
# a later node's window); the recorder's before the plant's, whose restart begins a new run
ORDER = ('fault_observer', 'ftc_controller', 'relay', 'recorder', 'plant')


def _first_after(times: list[float], t: float) -> float:
    later = [x for x in times if x >= t]
    return later[0] - t if later else float('inf')


def _tracking_error(bags: list[Path], origins: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """(wall stamps [s], max |q_des - q| [rad]) of every /joint_states in the bags, each sample
    against the trajectory of the plant instance that produced it (the newest origin before
    it)."""
    stamps, q = [], []
    for bag in bags:
        run = read_run(bag)
        js = run.get('/joint_states')
        stamps.append(js.stamp + run.origin)
        q.append(js.position[:, :2])
    stamps, q = np.concatenate(stamps), np.concatenate(q)
    order = np.argsort(stamps)
    stamps, q = stamps[order], q[order]
    origin = np.array(origins)[np.searchsorted(origins, stamps, side='right') - 1]
    traj = SinusoidalTrajectory()
    q_des = np.array([traj.sample(t)[0] for t in stamps - origin])
    return stamps, np.max(np.abs(q - q_des), axis=1)


def _window(stamps, t0: float, t1: float) -> np.ndarray:
    """The samples in [t0, t1), of which there must be more than 100."""
    window = (stamps >= t0) & (stamps < t1)
    assert np.count_nonzero(window) > 100, f'no samples in [{t0}, {t1})'
    return window


def _reconverged_after(stamps, error, t0: float, t1: float) -> float:
    """Seconds after t0 from which the error stays below CONVERGED up to t1."""
    window = _window(stamps, t0, t1)
    bad = stamps[window][error[window] >= CONVERGED]
    return 0.0 if bad.size == 0 else bad[-1] - t0


def _back_on_track_after(stamps, error, t0: float, t1: float) -> float:
    """Seconds after t0 at which the error first stays below CONVERGED for HOLD, in [t0, t1):
    the loop is back. A later excursion is not part of the recovery: a stall of this machine
    makes one on the wall clock with no node dead (the floods' figures, bench/flood.py)."""
    window = _window(stamps, t0, t1)
    t, bad = stamps[window], error[window] >= CONVERGED
    since, before = None, None
    for ti, b in zip(t, bad):
        if b or (before is not None and ti - before > GAP):
            since = None  # a gap in the samples holds nothing
        if not b and since is None:
            since = ti
        before = ti
        if since is not None and ti - since >= HOLD:
            return since - t0
    # held from `since` to the window's end (the next death, or the fault's end)
    return float('inf') if since is None else since - t0


def _trace(stamps, error, t0: float, t1: float, step: float = 0.5) -> str:
    """The error's max and the longest sample gap in each `step` of [t0, t1): what a failed
    recovery looked like."""
    rows = []
    for lo in np.arange(t0, t1, step):
        w = (stamps >= lo) & (stamps < min(lo + step, t1))
        gap = float(np.diff(stamps[w]).max()) if np.count_nonzero(w) > 1 else math.nan
        rows.append(f'+{lo - t0:.1f} s: max {error[w].max() if w.any() else math.nan:.3f} rad, '
                    f'{np.count_nonzero(w)} samples, gap {gap:.3f} s')
    return '; '.join(rows)


def _wait_back(graph: Graph, since: float, log: Path, pattern: str) -> float:
    """The ROS log time [s] of the first line of `log` holding `pattern` after `since`."""
    deadline = time.monotonic() + 30.0
    while not math.isfinite(back := _first_after(wg.log_times(log, pattern), since)):
        assert time.monotonic() < deadline, f'no {pattern!r} in {log} after {since}'
        wg.wait_until(time.time() + 0.1, graph)
    return since + back


def test_every_node_killed_and_restarted(tmp_path):
    out = tmp_path / 'run'
    logs = out / 'logs'
    graph, status_file, start = wg.start_graph(out, wg.SCENARIO)
    alive = 'a writer is alive again'
    # each death once the loop is back from the one before: a node's return (its first
    # message, seen by the node that reads it) takes 1-6 s here, by load
    returns = {'ftc_controller': (logs / 'plant.log', alive),
               'relay': (logs / 'ftc_controller.log', '/joint_states_delayed: ' + alive),
               'fault_observer': (logs / 'ftc_controller.log', 'fault_estimate: ' + alive)}
    kills, restarts, back = {}, {}, {}
    next_kill = start + 5.0
    try:
        for name in ORDER:
            wg.wait_until(next_kill, graph)
            if name == 'plant':
                before = wg.status(status_file)  # the first plant's record
            kills[name] = time.time()
            graph.kill(name, signal.SIGKILL)
            wg.wait_until(kills[name] + 0.5, graph, allowed_dead=(name,))
            restarts[name] = time.time()
            graph.restart(name)
            if name in returns:
                back[name] = _wait_back(graph, restarts[name], *returns[name])
                next_kill = back[name] + RECONVERGE_AFTER.get(name, RECONVERGE) + 1.5
            else:  # the recorder: nothing reads it; back when it is started again
                back[name] = restarts[name]
                next_kill = back[name] + RECONVERGE + 1.5
        deadline = time.monotonic() + 30.0
        while (new_start := wg.status(status_file)['start_stamp_ns'] * 1e-9) == start:
            assert time.monotonic() < deadline, 'the restarted plant never started'
            time.sleep(0.1)
        back['plant'] = new_start
        wg.wait_until(new_start + RECONVERGE + 2.0, graph)
        assert not graph.dead()
    finally:
        codes = graph.stop()
    assert all(c == 0 for c in codes.values()), codes  # the restarted ones stop cleanly too

    # the controller's death: the plant holds the arm by its timeout policy in time
    episodes = [(start + onset, start + last) for onset, last in before['timeout_episodes']]
    timeout = graph.params['plant']['command_timeout']
    onset = {n: min((o - kills[n] for o, _ in episodes if o >= kills[n]), default=np.inf)
             for n in ('ftc_controller', 'relay')}
    assert onset['ftc_controller'] <= timeout + SLACK, (onset, episodes)
    # the relay's: the controller stops at stale_timeout, then the plant's timeout
    stale = graph.params['ftc_controller']['stale_timeout']
    assert onset['relay'] <= stale + timeout + SLACK, (onset, episodes)

    # every death visible to the node that reads the dead one within LIVELINESS
    lost = 'a writer stopped asserting liveliness'
    seen = {
        'ftc_controller': _first_after(wg.log_times(logs / 'plant.log', lost),
                                       kills['ftc_controller']),
        'relay': _first_after(wg.log_times(logs / 'ftc_controller.log',
                                           '/joint_states_delayed: ' + lost), kills['relay']),
        'fault_observer': _first_after(wg.log_times(logs / 'ftc_controller.log',
                                                    'fault_estimate: ' + lost),
                                       kills['fault_observer']),
    }
    assert all(v <= LIVELINESS for v in seen.values()), seen
    assert wg.log_times(logs / 'ftc_controller.log', 'the fault estimate writer is dead')

    # the SIGKILLed recorder's bag is recoverable up to about its last flush
    bag0, bag1 = out / 'bag', out / 'bag.1'
    rec = recover(bag0)
    assert rec.truncated and rec.messages > 0
    stamps0 = read_run(bag0).get('/joint_states').stamp + read_run(bag0).origin
    # its flush_period (1 s), plus how far a loaded recorder lags what it is sent (2.28 s in
    # all once under a CPU hog, with other tests writing files beside: its fsync waits too)
    assert kills['recorder'] - stamps0[-1] < RECORDER_FLUSHED, (kills['recorder'], stamps0[-1])

    # the loop re-converges within RECONVERGE of each node's return
    stamps, error = _tracking_error([bag0, bag1], [start, new_start])
    # each window ends at the next death, or at the fault's end (its own transient, which the
    # loop rides out as any step: not a return's) where that leaves MIN_WINDOW to judge in; a
    # node back later than that (returns take longer under load) is judged across the fault's
    # end, its bound still counted from its return
    f = wg.SCENARIO['plant']
    fault_end = start + fault_case(f['fault_case'], time_shift=f['fault_time_shift']).t_off
    ends = {n: kills[after] for n, after in zip(ORDER, ORDER[1:])} | {ORDER[-1]: stamps[-1]}
    ends = {n: (fault_end if back[n] + MIN_WINDOW <= fault_end < e else e)
            for n, e in ends.items()}
    took = {n: _back_on_track_after(stamps, error, back[n], ends[n]) for n in ends}
    after = {n: round(float(error[(stamps >= back[n] + took[n]) & (stamps < ends[n])].max()), 3)
             for n in ends if math.isfinite(took[n])}
    print(f'\ntimeout policy engaged {onset} s after the kill; deaths seen after {seen} s; '
          f'back {({n: round(back[n] - restarts[n], 2) for n in back})} s after the restart; '
          f're-converged {took} s after that (max error after it {after} rad); recovered '
          f'{rec.messages} messages')
    late = {n: _trace(stamps, error, back[n], ends[n]) for n, v in took.items()
            if not v <= RECONVERGE_AFTER.get(n, RECONVERGE)}
    assert not late, (took, late)
    # the loop undisturbed from the observer's return (once back) to the next death
    calm = back['fault_observer'] + took['fault_observer']
    calm_end = min(kills[ORDER[ORDER.index('fault_observer') + 1]], stamps0[-1])
    if calm < fault_end < calm_end:
        if fault_end - calm >= MIN_WINDOW:
            calm_end = fault_end  # the calm before the fault's end
        elif calm_end - fault_end >= MIN_WINDOW:
            # too little of it before the fault's end: the calm once the loop is back from
            # that end, within RECONVERGE of it as from a return
            from_end = _back_on_track_after(stamps, error, fault_end, calm_end)
            assert from_end <= RECONVERGE, from_end
            calm = fault_end + from_end
        else:
            calm = calm_end  # the fault's end in the middle of too short a window
    if calm_end - calm >= MIN_WINDOW:
        assert _reconverged_after(stamps, error, calm, calm_end) <= 0.0, \
            _trace(stamps, error, calm, calm_end)
    else:
        warnings.warn(f"no calm window of {MIN_WINDOW:g} s between the observer's return and "
                      "the next death in this run (the fault's end in the way)")


# -- floods (tests/_wallgraph.py) -----------------------------------------------------------
def test_floods_of_bad_messages_on_every_input(tmp_path):
    """Every bad message is dropped and counted, no node dies, every valid command is applied,
    and the loop is not lost while each input topic is flooded. How much each flood disturbs
    the tracking against undisturbed runs is a figure: python bench/flood.py."""
    flooded = wg.flood_run(tmp_path / 'flood', flood=True)
    sent = flooded['sent']['sent']
    total = {topic: sum(kinds.values()) for topic, kinds in sent.items()}
    rate = {topic: n / flooded['sent']['seconds'][topic] for topic, n in total.items()}
    ctl = flooded['diagnostics']['ftc_controller']
    obs = flooded['diagnostics']['fault_observer']
    plant = flooded['plant']
    windows = wg.flood_windows(flooded)
    rms_mrad = {t: (wg.rms(flooded, *w) * 1e3).round(1).tolist() for t, w in windows.items()}
    print(f"\nflood: {({k: round(v) for k, v in rate.items()})} msg/s per topic; tracking RMS "
          f"per flooded topic {rms_mrad} mrad; "
          f"plant {plant['state']}, rejected {plant['commands_rejected']}; controller dropped "
          f"{ctl['samples_dropped']} samples, {ctl['estimates_dropped']} estimates, "
          f"{ctl['origins_dropped']} origins; observer dropped {obs['dropped']}")
    # no node died (a plant that ended its run by the safety stop exits 0 too)
    assert set(flooded['alive']) >= {'relay', 'fault_observer', 'ftc_controller', 'recorder'}
    assert all(c == 0 for c in flooded['codes'].values()), flooded['codes']
    # every command the controller computed was applied (none lost behind the flood)
    assert plant['commands_accepted'] == int(ctl['commands']), (plant, ctl)
    assert len(rate) == wg.FLOOD_TOPICS and all(r >= 900.0 for r in rate.values()), rate
    # every bad message counted where it arrived
    assert plant['commands_rejected'] == total['/ftc_controller/commands']
    assert int(ctl['estimates_dropped']) == total['/fault_observer/fault_estimate']
    # origins: a latched topic of depth 1 drops what its reader has not taken yet, so fewer
    # arrive than were sent; none was adopted (the origin was announced once and never moved)
    assert 0 < int(ctl['origins_dropped']) <= total['/plant/origin']
    assert len(flooded['origin_log']) == 1, flooded['origin_log']
    # direct and relayed (the relay forwards what is on /joint_states, as a network would)
    assert int(ctl['samples_dropped']) >= total['/joint_states_delayed']
    assert int(obs['dropped']) >= total['/joint_states_delayed']
    # the wrong-typed publishers reached nobody's recording
    assert flooded['types']['/joint_states'] == 'sensor_msgs/msg/JointState'
    # the loop is not lost during any flood (how much it is disturbed: bench/flood.py)
    for topic, (a, b) in windows.items():
        w = (flooded['t'] >= a) & (flooded['t'] < b)
        assert np.count_nonzero(w) > 100 and np.max(np.abs(flooded['error'][w])) < wg.LOST, (
            topic, np.max(np.abs(flooded['error'][w])))
