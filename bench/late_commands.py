"""Late commands in the reference loop: the loop closed on its own observer with each
command reaching the plant a seeded uniform 0..L physics steps late (what a loaded machine
does on the wall clock), with the plant taking commands on the control grid
(`plant.command_grid: true`, the default) and on arrival (false).

    python bench/late_commands.py [--seconds 45] [--case 2] [--late 0,2,4,9]

Printed per row: whether the run stayed bounded, the tracking RMS after the 5 s start
transient, and the largest |f_hat - f| over the estimates after 5 s (the delayed frame).
The scenario is the soak's: PDSMC + predictor, td = 0.5 s, 200 Hz, the certified observer.
"""
from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def run(args: tuple[int, float, int, bool]) -> dict:
    from ftc_analysis.scenario import from_dict
    from ftc_analysis.sim import simulate
    case, seconds, late, grid = args
    scn = from_dict({
        'name': 'late', 'duration': seconds,
        'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
        'plant': {'fault_case': case, 'command_grid': grid}, 'network': {'delay': 0.5},
        'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
        'fault_estimate': 'observer', 'observer': {'design': 'certified',
                                                   'jump_detection': True}})
    rng = np.random.default_rng(1)
    r = simulate(scn, command_lateness=(lambda i: rng.integers(0, late + 1)))
    m = r.t > 5.0
    te, fe = r.extras['estimate_t'], r.extras['estimate_f'][:, 0]
    err = np.abs(fe - np.interp(te, r.t, r.fault_torque[:, 0]))[te > 5.0]
    return {'late': late, 'grid': grid, 'diverged_at': r.diverged_at,
            'rms': np.sqrt(np.mean((r.q - r.q_des)[m] ** 2, axis=0)),
            'f_err': float(err.max()) if err.size else float('nan')}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--seconds', type=float, default=45.0)
    ap.add_argument('--case', type=int, default=2, help='fault case (0 none, 2 slow sine)')
    ap.add_argument('--late', default='0,2,4,9', help='largest lateness per row [steps]')
    args = ap.parse_args()
    lates = [int(v) for v in args.late.split(',')]
    jobs = [(args.case, args.seconds, late, grid) for late in lates for grid in (True, False)]
    print(f'bench/late_commands.py: fault case {args.case}, {args.seconds:g} s, commands '
          'late by a uniform 0..L physics steps (1 ms each)', flush=True)
    print('  L [ms]  plant takes commands   bounded   RMS q1 / q2 [rad]   max |f_hat - f| [N m]')
    with ProcessPoolExecutor(2) as pool:
        for r in pool.map(run, jobs):
            print(f"  {r['late']:5d}   {'on the control grid' if r['grid'] else 'on arrival':20s} "
                  f"{'yes' if r['diverged_at'] is None else 'no, ' + format(r['diverged_at'], '.1f') + ' s':9s} "
                  f"{r['rms'][0]:8.4f} / {r['rms'][1]:.4f}   {r['f_err']:10.3f}", flush=True)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
