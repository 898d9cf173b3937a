"""A dead observer on the wall clock: the observer SIGKILLed while the controller compensates
its estimate during case 3's ramp (half slope), restarted 8 s later; the same graph with the
stale-estimate policy 'zero' (compensate nothing) and 'hold' (the default: the estimate carried
by its slope, a restarted one taken over along a smoothstep), one after another.

    python bench/dead_observer.py [--dead 8] [--carry-bound NM] [--policies zero,hold]
                                  [--json OUT.json] [--out DIR]

The loop: PDSMC with the predictor, td = 0.5 s, 200 Hz, the certified observer with jump
detection, the five processes of `ftc-run --wall-clock` (tests/_wallgraph.py). Prints per policy
the largest tracking error |q_des - q| over the `--dead` seconds after the kill, the largest
step of the command between two ticks after the restart, and how long after the restart the
new observer's estimate was back within 0.5 N m of the true fault.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
import _wallgraph as wg  # noqa: E402
from ftc_analysis.bagdata import read_run  # noqa: E402
from ftc_analysis.scenario import from_dict  # noqa: E402
from ftc_bringup.runner import Graph  # noqa: E402
from ftc_bringup.system import CONTROL_PATH_NICE, control_path, node_parameters  # noqa: E402
from manip_model import SinusoidalTrajectory  # noqa: E402

SCENARIO = {
    'name': 'dead_observer', 'duration': 600.0,  # stopped before
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 3, 'fault_scale': 0.5, 'fault_time_shift': -16.0},  # ramp at 4 s
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}
KILL_AT = 12.0  # [s of plant time]: 8 s into the ramp
BACK = 0.5      # [N m]: the estimate is back within this of the true fault


def one_run(out: Path, policy: str, dead: float, carry_bound: float | None) -> dict:
    scn = from_dict(SCENARIO)
    params = node_parameters(scn, str(out / 'bag'), 'wall')
    status_file = out / 'plant_status.json'
    params['plant'].update({'run_status_file': str(status_file), 'progress_period': 0.5})
    params['ftc_controller']['stale_estimate_policy'] = policy
    if carry_bound is not None:
        params['ftc_controller']['stale_carry_bound'] = carry_bound
    graph = Graph(out, params, dict(os.environ),
                  nice=dict.fromkeys(control_path(scn), CONTROL_PATH_NICE))
    graph.start_all()
    try:
        deadline = time.monotonic() + 60.0
        while not status_file.exists():
            assert time.monotonic() < deadline and not graph.dead(), 'the plant never started'
            time.sleep(0.1)
        start = wg.status(status_file)['start_stamp_ns'] * 1e-9
        wg.wait_until(start + KILL_AT, graph)
        graph.kill('fault_observer', signal.SIGKILL)
        wg.wait_until(start + KILL_AT + dead, graph, allowed_dead=('fault_observer',))
        graph.restart('fault_observer')
        restart = time.time() - start
        wg.wait_until(start + KILL_AT + dead + 8.0, graph)
    finally:
        graph.stop()
    run = read_run(out / 'bag')
    js, est = run.get('/joint_states'), run.get('/fault_observer/fault_estimate')  # N f_hat
    truth, cmd = run.get('/plant/true_fault'), run.get('/ftc_controller/command_stamped')
    traj = SinusoidalTrajectory()
    q_des = np.array([traj.sample(t)[0] for t in js.stamp])
    err = np.max(np.abs(q_des - js.position[:, :2]), axis=1)
    during = (js.stamp >= KILL_AT) & (js.stamp < KILL_AT + dead)
    after_restart = est.stamp >= restart - 0.5  # estimates of samples after the restart
    f_true = truth.effort[np.clip(np.searchsorted(truth.stamp, est.stamp), 0,
                                  len(truth.stamp) - 1), 0]
    close = after_restart & (np.abs(est.effort[:, 0] - f_true) < BACK)
    # the first sample from which it stays close for 1 s
    back = float('inf')
    for i in np.flatnonzero(close):
        window = after_restart & (est.stamp >= est.stamp[i]) & (est.stamp < est.stamp[i] + 1.0)
        if np.all(close[window]):
            back = float(est.stamp[i] - restart)
            break
    late = cmd.stamp >= restart
    u = cmd.effort[late][:, :2]
    u = u[np.all(np.isfinite(u), axis=1)]  # (a tick without a command has none)
    steps = np.max(np.abs(np.diff(u, axis=0)), axis=1) if len(u) > 1 else np.zeros(1)
    before = (js.stamp >= KILL_AT - dead) & (js.stamp < KILL_AT)
    return {'policy': policy, 'max_error_before_kill_rad': float(np.max(err[before])),
            'max_error_while_dead_rad': float(np.max(err[during])),
            'max_error_after_restart_rad': float(np.max(err[js.stamp >= restart])),
            'estimate_back_after_restart_s': back,
            'largest_command_step_after_restart_Nm': float(np.max(steps)),
            'restart_plant_time_s': restart}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--dead', type=float, default=8.0, help='seconds dead (default 8)')
    ap.add_argument('--carry-bound', type=float,
                    help="hold: the controller's stale_carry_bound [N m] (default its own)")
    ap.add_argument('--policies', default='zero,hold', help='in this order (default zero,hold)')
    ap.add_argument('--json', type=Path, help='also write the figures here')
    ap.add_argument('--out', type=Path,
                    help="keep each run's bag and logs under this directory (default: removed)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix='ftc_dead_observer_') as tmp:
        root = args.out or Path(tmp)
        runs = [one_run(root / f'{i}_{p}', p, args.dead, args.carry_bound)
                for i, p in enumerate(args.policies.split(','))]
    for r in runs:
        print(f"{r['policy']:>5}: max |e| {r['max_error_before_kill_rad']:.3f} rad over the "
              f"{args.dead:g} s before the kill, {r['max_error_while_dead_rad']:.3f} rad over the "
              f"{args.dead:g} s dead, {r['max_error_after_restart_rad']:.3f} rad after the "
              f"restart; estimate back within {BACK} N m "
              f"{r['estimate_back_after_restart_s']:.2f} s after the restart; largest command "
              f"step after it {r['largest_command_step_after_restart_Nm']:.2f} N m")
    for policy in dict.fromkeys(r['policy'] for r in runs):
        mine = [r for r in runs if r['policy'] == policy]

        def span(key: str, unit: str) -> str:
            values = [r[key] for r in mine]
            return f'{min(values):.2f}-{max(values):.2f} {unit}'
        print(f"figure: {policy}, {len(mine)} run(s): max |e| while dead "
              f"{span('max_error_while_dead_rad', 'rad')}, after the restart "
              f"{span('max_error_after_restart_rad', 'rad')}; estimate back "
              f"{span('estimate_back_after_restart_s', 's')} after the restart")
    if args.json:
        args.json.write_text(json.dumps(runs, indent=2))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
