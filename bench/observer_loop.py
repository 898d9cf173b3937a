"""Fault estimation in the reference loop (PDSMC, 100 s): for each fault case and gain set,
the estimation RMS and worst error from 3 s after onset to the end of the fault, the first
detection, and the tracking RMS from t = 5 s.

Run: source scripts/env.sh && python bench/observer_loop.py TD COMPENSATION
     (e.g. 0.0 none, or 0.5 predictor)
"""
from __future__ import annotations

import sys

import numpy as np

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from manip_plant.faults import fault_case

WINDOWS = {1: (30.0, 60.0), 2: (25.0, 75.0), 3: (20.0, 80.0)}


def main() -> None:
    td, comp = float(sys.argv[1]), sys.argv[2]
    for gains, gamma_a in (('paper', 1000.0), ('lmi', 100.0)):
        for case in (1, 2, 3):
            r = simulate(from_dict({
                'duration': 100.0, 'network': {'delay': td}, 'plant': {'fault_case': case},
                'controller': {'delay_compensation': comp}, 'fault_estimate': 'observer',
                'observer': {'gains': gains, 'gamma_a': gamma_a}}))
            et, ef = r.extras['estimate_t'], r.extras['estimate_f'][:, 0]
            err = ef - np.array([fault_case(case)(t)[0] for t in et])
            on, off = WINDOWS[case]
            m = (et >= on + 3.0) & (et <= off)
            e = np.abs(r.q_des - r.q)[r.t >= 5.0]
            est = (f'RMS {np.sqrt(np.mean(err[m] ** 2)):.3f} max {np.abs(err[m]).max():.3f}'
                   if m.any() else 'n/a (run stopped)')
            print(f"td={td:g} {comp} gains={gains} Ga={gamma_a:g} case {case}: estimate {est}; "
                  f"first detection {r.extras['fault_onset']} (onset {on:g}); tracking RMS "
                  f"{np.sqrt(np.mean(e ** 2, axis=0)).round(4).tolist()}; "
                  + ('bounded' if r.diverged_at is None else f'DIVERGED at {r.diverged_at:.2f}'),
                  flush=True)


if __name__ == '__main__':
    main()
