"""What one model call costs on an arm from its URDF (manip_model.urdf_arm on Pinocchio), beside
the paper's two-link arm's compiled step, in the same run: the figures that size an n-joint loop.

    python bench/urdf_arm.py [--robots panda,ur5] [--calls 20000]

Prints per robot the microseconds per call of Pinocchio's ABA, CRBA, nonLinearEffects and
Coriolis matrix called from Python, of UrdfArm.forward_dynamics (the same ABA behind its input
checks), and of one RK4 step on ABA, against one compiled RK4 step of the two-link arm
(manip_model.kernels.rk4_step_jit); then what a loop at 1 kHz physics and 200 Hz control
would spend per second of plant time on the plant's RK4 alone and on a predictor that walks
the whole horizon (td = 0.5 s at 1 ms) at every tick, as real-time factors (1 = as fast as the
plant's clock). Figures only; nothing is asserted.
"""
from __future__ import annotations

import argparse
import time

import numpy as np


def per_call_us(f, args, calls: int) -> float:
    f(*args)
    t = time.perf_counter()
    for _ in range(calls):
        f(*args)
    return (time.perf_counter() - t) / calls * 1e6


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--robots', default='panda,ur5')
    ap.add_argument('--calls', type=int, default=20000)
    args = ap.parse_args(argv)
    import pinocchio as pin

    from manip_model import TwoLinkArm
    from manip_model.kernels import arm_params, rk4_step_jit
    from manip_model.urdf_arm import load_arm

    p = arm_params(TwoLinkArm())
    x2, tau2 = np.array([0.1, 0.2, 0.3, 0.4]), np.zeros(2)
    base = per_call_us(rk4_step_jit, (p, x2, tau2, tau2, tau2, 1e-3), args.calls)
    print(f'two-link, one compiled RK4 step: {base:.2f} us')
    for name in args.robots.split(','):
        arm = load_arm(name)
        m, d = arm.model, arm.data
        q, v, tau = arm.middle(), 0.1 * np.ones(arm.n), np.zeros(arm.n)

        def rk4(x, h=1e-3):
            n = arm.n

            def f(y):
                return np.concatenate([y[n:], pin.aba(m, d, y[:n], y[n:], tau)])
            k1 = f(x)
            k2 = f(x + 0.5 * h * k1)
            k3 = f(x + 0.5 * h * k2)
            k4 = f(x + h * k3)
            return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

        figures = {
            'aba': per_call_us(pin.aba, (m, d, q, v, tau), args.calls),
            'crba': per_call_us(pin.crba, (m, d, q), args.calls),
            'nle': per_call_us(pin.nonLinearEffects, (m, d, q, v), args.calls),
            'coriolis': per_call_us(pin.computeCoriolisMatrix, (m, d, q, v), args.calls),
            'UrdfArm.forward_dynamics': per_call_us(arm.forward_dynamics, (q, v, tau),
                                                    args.calls // 4),
            'RK4 step on ABA': per_call_us(rk4, (np.concatenate([q, v]),), args.calls // 4),
        }
        print(f'{name} ({arm.n} joints), us per call from Python: ' + ', '.join(
            f'{k} {u:.2f}' for k, u in figures.items())
              + f"; RK4 step {figures['RK4 step on ABA'] / base:.0f}x the two-link's compiled one")
        step = figures['RK4 step on ABA'] * 1e-6  # [s]
        plant = 1.0 / (1000 * step)
        walk = 1.0 / (1000 * step + 200 * 500 * step)
        print(f'  at 1 kHz physics: the plant alone runs at {plant:.0f}x real time; with a '
              f'predictor walking 0.5 s at 1 ms at each of 200 ticks/s, {walk:.2f}x')
        print(f"figure: {name}: ABA {figures['aba']:.1f} us, RK4 step on ABA "
              f"{figures['RK4 step on ABA']:.0f} us ({figures['RK4 step on ABA'] / base:.0f}x "
              f"the two-link's compiled step); plant alone {plant:.0f}x real time, with a "
              f'whole-horizon predictor walk {walk:.2f}x')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
