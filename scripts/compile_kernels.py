"""Compile the numba kernels the nodes run into their on-disk caches, so that no node and no
test compiles one at its start (a few seconds each): the plant's step (manip_plant.plant),
the predictor's walk over its command history (ftc_controller.predictor), the certified
observer's interval (fault_observer.certified_step), the controller's laws and slope fit
(ftc_controller.laws, ftc_controller.fault_rate), the trajectory (manip_model.trajectory) and
the jump detector (fault_observer.jump_detector), the arm's RK4 step alone
(manip_model.kernels, which the tests call), the observer runtime's one composition of
them (fault_observer.certified_observer.observe_jit, with and without jump detection: it
compiles on its first sample, some 20 s under load, and an observer node that compiled it in
a wall-clock graph answered nothing meanwhile), and the reference loop's kernel
(ftc_analysis.fastloop, about 20 s); and the default certified observer design into the design
store (fault_observer.design_cache). scripts/setup.sh runs it after each build,
with the install space on the path; numba then loads them from the cache in every process."""
from __future__ import annotations

import time

import numpy as np

from fault_observer.certified import CertifiedGains, CertifiedSpec
from fault_observer.certified_observer import CertifiedFaultObserver
from fault_observer.design_cache import stored_design
from fault_observer.jump_detector import JumpDetector, MomentumInnovation
from ftc_controller.fault_rate import FaultRateEstimator
from ftc_controller.laws import make_law
from ftc_controller.predictor import IncrementalPredictor
from manip_model import SinusoidalTrajectory, TwoLinkArm
from manip_plant.plant import PlantSimulator


def main() -> None:
    t0 = time.perf_counter()
    # each compiles (or loads) its kernels in its constructor, with the argument types the
    # runtimes pass; gains of zeros: no design is needed for that
    PlantSimulator()
    IncrementalPredictor(TwoLinkArm(), np.ones((2, 1)))
    FaultRateEstimator(1)
    make_law('pdsmc')
    trajectory = SinusoidalTrajectory()
    trajectory.sample(0.0)
    trajectory.sample_many(np.zeros(1))
    CertifiedFaultObserver(CertifiedGains(np.zeros((4, 4)), np.zeros((1, 4))))
    MomentumInnovation()
    stored_design(TwoLinkArm(), np.ones((2, 1)), CertifiedSpec())
    JumpDetector()
    # the arm's step alone, the tests' handle on the equations (manip_model.kernels)
    from manip_model.kernels import arm_params, rk4_hold_jit, rk4_step_jit
    x, tau = np.zeros(4), np.zeros(2)
    rk4_step_jit(arm_params(TwoLinkArm()), x, tau, tau, tau, 1e-3)
    rk4_hold_jit(arm_params(TwoLinkArm()), x, tau, 1e-3, 1)
    # the observer node's path: a few samples through the runtime, which calls observe_jit
    from fault_observer.params import SPEC as OBSERVER_SPEC
    from fault_observer.runtime import ObserverRuntime
    for jumps in (False, True):
        rt = ObserverRuntime(OBSERVER_SPEC.resolve({'design': 'certified',
                                                    'jump_detection': jumps}))
        for k in range(3):
            rt.on_sample(0.005 * k, np.zeros(4), np.zeros(2))
    # the compiled reference loop: its arrays have the same types for every scenario it runs
    from ftc_analysis.scenario import from_dict
    from ftc_analysis.sim import simulate
    simulate(from_dict({'duration': 0.01, 'fault_estimate': 'oracle'}), fast=True)
    print(f'[setup] numba kernels compiled and cached ({time.perf_counter() - t0:.1f} s)')


if __name__ == '__main__':
    main()
