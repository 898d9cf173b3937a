"""Compile the numba kernels the nodes run into their on-disk caches, so that no node and no
test compiles one at its start (a few seconds each): the plant's step (manip_plant.plant),
the predictor's walk over its command history (ftc_controller.predictor), the certified
observer's interval (fault_observer.certified_step), the controller's laws and slope fit
(ftc_controller.laws, ftc_controller.fault_rate), the trajectory (manip_model.trajectory) and
the jump detector (fault_observer.jump_detector), and the reference loop's kernel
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
    # the compiled reference loop: its arrays have the same types for every scenario it runs
    from ftc_analysis.scenario import from_dict
    from ftc_analysis.sim import simulate
    simulate(from_dict({'duration': 0.01, 'fault_estimate': 'oracle'}), fast=True)
    print(f'[setup] numba kernels compiled and cached ({time.perf_counter() - t0:.1f} s)')


if __name__ == '__main__':
    main()
