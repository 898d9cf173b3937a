"""Open-loop checks of a fault observer: the plant (manip_plant.plant.PlantSimulator, RK4 at
the physics rate) under a PD with gravity compensation on the desired trajectory of section
5.2, no fault compensation, no delay (the observer runs in the delayed frame, so a delay only
shifts its input in time), samples at `rate`. Pure; the tests and `design-gains --simulate`
use it.

Timing as in the graph and the reference simulation: the sample at t_k carries q, dq and the
torque the plant holds from t_k; the command computed from it acts from the next physics step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manip_model import SinusoidalTrajectory, TwoLinkArm


@dataclass
class OpenLoopRun:
    t: np.ndarray        # sample times [s]
    x: np.ndarray        # measured state [q, dq] at the samples
    u: np.ndarray        # the effort each sample reports [N m]
    f: np.ndarray        # true fault f(t) at the samples (p components) [N m]
    f_hat: np.ndarray    # the observer's estimate at the samples
    events: list         # the JumpEvents of the detector, if one ran


def run_open_loop(observer=None, fault=None, duration: float = 20.0, rate: float = 200.0,
                  physics_rate: float = 1000.0, kp: float = 100.0, kd: float = 20.0,
                  arm: TwoLinkArm | None = None, detector=None, innovation=None,
                  use_velocity: bool = True) -> OpenLoopRun:
    """Run the plant with `fault` (a manip_plant.faults profile) and feed every sample to
    `observer` (update(t, q, u, dq) when use_velocity, else update(t, q, u)). With a
    `detector` (fault_observer.jump_detector.JumpDetector) and an `innovation`
    (MomentumInnovation), a detected jump is applied to the observer (apply_jump), as the
    jump_detector docstring says. events: the JumpEvents."""
    from manip_plant.faults import ZeroFault
    from manip_plant.plant import PlantSimulator
    arm = arm or TwoLinkArm()
    traj = SinusoidalTrajectory()
    q0, dq0, _ = traj.sample(0.0)
    plant = PlantSimulator(arm=arm, fault=fault or ZeroFault(), physics_rate=physics_rate,
                           x0=np.concatenate([q0, dq0]), command_timeout=1e9)
    every = int(round(physics_rate / rate))
    steps = int(round(duration * physics_rate))
    ts, xs, us, fs, fh, events = [], [], [], [], [], []
    f_hat = np.zeros(plant.N.shape[1])
    for k in range(steps):
        pending = None
        if k % every == 0:
            t, x, u = plant.t, plant.x.copy(), plant.held_torque()
            if observer is not None:
                f_prior = observer.f_hat.copy()
                if use_velocity:
                    f_hat = observer.update(t, x[:2], u, x[2:]).copy()
                else:
                    f_hat = observer.update(t, x[:2], u).copy()
                f_bar = None if innovation is None else innovation.update(t, x[:2], x[2:], u)
                if detector is not None and f_bar is not None:
                    ev = detector.update(t, f_bar, f_prior)  # f_prior: reference='estimate'
                    if ev is not None:
                        if use_velocity:
                            observer.apply_jump(ev.level - observer.f_hat)
                        else:
                            observer.apply_jump(ev.level - observer.f_hat, dq=x[2:])
                        f_hat = observer.f_hat.copy()
                        events.append(ev)
            ts.append(t), xs.append(x), us.append(u), fs.append(plant.fault(t)), fh.append(f_hat)
            qd, dqd, _ = traj.sample(t)
            pending = kp * (qd - x[:2]) + kd * (dqd - x[2:]) + arm.gravity(x[:2])
        plant.step()
        if pending is not None:
            plant.set_command(pending)
    return OpenLoopRun(np.array(ts), np.array(xs), np.array(us), np.array(fs), np.array(fh),
                       events)


def settle_time(run: OpenLoopRun, t_step: float, t_end: float, band: float) -> float:
    """Time after t_step from which |f_hat - f| <= band up to t_end (inf if never)."""
    m = (run.t >= t_step) & (run.t <= t_end)
    err = np.abs(run.f_hat[m] - run.f[m]).max(axis=1)
    bad = np.nonzero(err > band)[0]
    if bad.size == 0:
        return 0.0
    if bad[-1] == err.size - 1:
        return float('inf')
    return float(run.t[m][bad[-1] + 1] - t_step)


def main() -> int:
    """Print the open-loop figures of the certified observer beside the paper's gains:
    python -m fault_observer.openloop (about a minute)."""
    from manip_plant.faults import ConstantFault, fault_case

    from .certified_observer import CertifiedFaultObserver, make_certified_observer
    from .jump_detector import JumpDetector, MomentumInnovation
    from .observer import FaultObserver
    obs0, cert = make_certified_observer()
    gains = obs0.gains

    def make(name):
        return (CertifiedFaultObserver(gains), True) if name == 'certified' \
            else (FaultObserver(), False)

    print(f'certified observer: alpha {cert.alpha:g} 1/s, certified 1 % time '
          f'{cert.settle_1pct:.3f} s; paper: L, Ra of section 5.1, Gamma_a 1000. '
          'Open loop (PD + gravity on the desired trajectory), 200 Hz samples, 1 kHz physics')
    for name in ('certified', 'paper'):
        for det in (False, True):
            o, v = make(name)
            kw = dict(detector=JumpDetector(), innovation=MomentumInnovation()) if det else {}
            r = run_open_loop(o, fault_case(1, time_shift=-25.0), duration=12.0,
                              use_velocity=v, **kw)
            print(f'  {name:9s} step 13.5 N m at 5 s{" + jump detector" if det else "":17s}: '
                  f'within 1 % after {settle_time(r, 5.0, 12.0, 0.135):.3f} s')
        o, v = make(name)
        r = run_open_loop(o, None, duration=10.0, use_velocity=v)
        print(f'  {name:9s} no fault, 10 s: max |f_hat| {np.abs(r.f_hat).max():.4f} N m '
              f'(after 2 s {np.abs(r.f_hat[r.t > 2.0]).max():.4f})')
        o, v = make(name)
        det = JumpDetector()
        r = run_open_loop(o, fault_case(2), duration=100.0, detector=det,
                          innovation=MomentumInnovation(), use_velocity=v)
        m = (r.t >= 30.0) & (r.t <= 75.0)
        rms = np.sqrt(np.mean((r.f_hat[m, 0] - r.f[m, 0]) ** 2))
        print(f'  {name:9s} case 2, 100 s: RMS error on [30, 75] s {100 * rms / 13.5:.3f} % of '
              f'the amplitude; jump alarms {len(r.events)}')
        for label, fault, t_j in (
                ('case 3 printed jump 21 -> 3 N m', fault_case(3, time_shift=-45.0), 5.0),
                ('step 0 -> 18 N m at 2.0023 s', ConstantFault(18.0, 2.0023, 1e9), 2.0023)):
            o, v = make(name)
            r = run_open_loop(o, fault, duration=t_j + 0.5, detector=JumpDetector(),
                              innovation=MomentumInnovation(), use_velocity=v)
            ev = [e for e in r.events if e.t > t_j][0]
            print(f'  {name:9s} {label}: event {1e3 * (ev.t - t_j):.1f} ms after the jump, '
                  f'level {ev.level[0]:.3f} N m; within 1 % of 18 N m after '
                  f'{settle_time(r, t_j, t_j + 0.2, 0.18):.3f} s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
