"""Compile the numba kernels into their on-disk caches, so that no node and no test compiles
one at its start (a few seconds each): the arm's RK4 (manip_model.kernels), the plant's step
(manip_plant.plant), the predictor's walk over its command history
(ftc_controller.predictor), the certified observer's interval
(fault_observer.certified_step) and the controller's slope fit (ftc_controller.fault_rate).
scripts/setup.sh runs it after each build, with the install space on the path; numba then
loads them from the cache in every process."""
from __future__ import annotations

import time

import numpy as np

from fault_observer import certified_step
from ftc_controller.fault_rate import FaultRateEstimator
from ftc_controller.predictor import IncrementalPredictor
from manip_model import TwoLinkArm
from manip_model.kernels import arm_params, rk4_hold_jit, rk4_step_jit
from manip_plant.plant import PlantSimulator


def main() -> None:
    t0 = time.perf_counter()
    arm = TwoLinkArm()
    p, x, u = arm_params(arm), np.zeros(4), np.zeros(2)
    rk4_step_jit(p, x, u, u, u, 1e-3)
    rk4_hold_jit(p, x, u, 1e-3, 1)
    # these compile in their constructors
    IncrementalPredictor(arm, np.ones((2, 1)))
    FaultRateEstimator(1)
    PlantSimulator()
    certified_step.interval_jit(p, np.zeros((5, 4)), np.ones((2, 1)), 50.0, 1e-3, 1e-3, x,
                                np.zeros(1), 1e-3, x, u, x, u)
    print(f'[setup] numba kernels compiled and cached ({time.perf_counter() - t0:.1f} s)')


if __name__ == '__main__':
    main()
