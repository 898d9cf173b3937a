"""Cost and accuracy of the delay predictors in the reference loop (td = 0.5 s, 1 kHz,
PDSMC, oracle fault estimate, fault case 3 shifted to act from t = 2 s).

Run: source scripts/env.sh && python bench/predictor.py [--seconds 10]
Prints the mean and worst time per predict() call of each predictor in the same run, their
ratio, and the largest difference between the incremental and the exact prediction.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import ftc_analysis.sim as sim
import ftc_controller.runtime as controller_runtime
from ftc_analysis.scenario import from_dict
from ftc_controller.predictor import ExactPredictor, IncrementalPredictor


def timed(cls):
    class Timed(cls):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.cost: list[float] = []
            self.out: list[np.ndarray] = []

        def predict(self, *args):
            c0 = time.perf_counter()
            x = super().predict(*args)
            self.cost.append(time.perf_counter() - c0)
            self.out.append(x)
            return x
    return Timed


def run(cls, seconds: float):
    made = []

    def make(kind, arm, N, h, horizon, fault_history):
        made.append(timed(cls)(arm, N, h, horizon, fault_history=fault_history))
        return made[-1]
    controller_runtime.make_predictor = make  # what ControllerRuntime builds its predictor with
    scn = from_dict({'duration': seconds, 'network': {'delay': 0.5},
                     'plant': {'fault_case': 3, 'fault_time_shift': -18.0}})
    # the interpreted loop: it calls the predictor's Python interface, which this times
    sim.simulate(from_dict({'duration': 0.6}), fast=False)  # compile the kernels first
    made.clear()
    r = sim.simulate(scn, fast=False)
    return made[0], r


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seconds', type=float, default=10.0)
    a = ap.parse_args()
    inc, r_inc = run(IncrementalPredictor, a.seconds)
    ex, r_ex = run(ExactPredictor, a.seconds)
    n = min(len(inc.out), len(ex.out))
    diff = np.max(np.abs(np.array(inc.out[:n])[:, :2] - np.array(ex.out[:n])[:, :2]))
    print(f'bench/predictor.py: {a.seconds:g} s closed loop, td = 0.5 s, 1 kHz')
    for name, p in (('exact', ex), ('incremental', inc)):
        c = np.array(p.cost) * 1e3
        print(f'{name:12s} {len(c):6d} calls  mean {c.mean():7.3f} ms  p99 '
              f'{np.percentile(c, 99):7.3f} ms  max {c.max():7.3f} ms')
    print(f'exact / incremental mean cost: {np.mean(ex.cost) / np.mean(inc.cost):.1f}x; '
          f'largest |q_incremental - q_exact| {diff:.2e} rad; '
          f'sim real-time factor {r_inc.real_time_factor:.1f} (incremental) vs '
          f'{r_ex.real_time_factor:.1f} (exact)')


if __name__ == '__main__':
    main()
