"""The reference simulation: plant, network delay line, fault estimate and controller, built
from the same pure modules as the ROS nodes, on one fixed time grid (no middleware).

Timing, as in the ROS graph: at each physics step t_k the plant publishes its sample (state
and the torque it holds for [t_k, t_k+1)); the delay line releases what is due by t_k; the
controller (every control period) computes a command from the latest released sample, which
the plant applies from the next step on (one physics step of actuation latency, as a command
published after the sample can at best act from the next step).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ftc_controller.laws import make_law
from ftc_controller.fault_rate import FaultRateEstimator
from ftc_controller.loop import DelayCompensatedLaw
from ftc_controller.predictor import make_predictor
from manip_model import SinusoidalTrajectory, TwoLinkArm
from manip_plant.faults import BoundedDisturbance, ZeroDisturbance, fault_case
from manip_plant.plant import PlantSimulator
from netdelay_relay.delay_line import DelayLine, default_max_queue

from .scenario import Scenario, ScenarioError


@dataclass
class SimResult:
    """Time series at the publish rate. Units: s, rad, rad/s, N m."""

    scenario: Scenario
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    qd: np.ndarray
    u: np.ndarray
    fault_torque: np.ndarray
    f_hat: np.ndarray
    diverged_at: float | None
    wall_time: float
    extras: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        simulated = self.t[-1] + (self.t[1] - self.t[0] if len(self.t) > 1 else 0.0)
        return simulated / self.wall_time if self.wall_time > 0 else math.inf

    def save_npz(self, path: str) -> None:
        np.savez_compressed(path, t=self.t, q=self.q, qdot=self.qdot, qd=self.qd, u=self.u,
                            fault_torque=self.fault_torque, f_hat=self.f_hat,
                            diverged_at=np.nan if self.diverged_at is None else self.diverged_at)


def build_plant(scn: Scenario, arm: TwoLinkArm) -> PlantSimulator:
    p = scn['plant']
    disturbance = (BoundedDisturbance(p['disturbance_bound'], seed=scn['seed'])
                   if p['disturbance_bound'] > 0 else ZeroDisturbance())
    return PlantSimulator(
        arm=arm, fault=fault_case(p['fault_case'], p['fault_case3_form'], p['fault_scale'],
                                  p['fault_time_shift']),
        disturbance=disturbance, physics_rate=scn['rates']['physics'],
        x0=np.concatenate([p['initial_position'], p['initial_velocity']]).astype(float),
        effort_limit=p['effort_limit'],
        # the reference loop never starves the plant of commands
        command_timeout=1e9)


def make_observer(scn: Scenario, arm: TwoLinkArm, N):
    """The fault observer of the scenario's `observer` section: gains 'paper' (default),
    'lmi' (solved now) or a design-gains file; gamma_a, fmax, threshold, hold_time,
    max_substep, input_step (default: the physics step)."""
    from fault_observer.design_gains import load_gains
    from fault_observer.lmi import LMIInputs, design
    from fault_observer.observer import FaultObserver, ObserverGains
    o = dict(scn['observer'])
    unknown = set(o) - {'gains', 'gamma_a', 'fmax', 'threshold', 'hold_time', 'lmi_gamma',
                        'max_substep', 'input_step'}
    if unknown:
        raise ScenarioError(f'unknown observer keys {sorted(unknown)}')
    source = o.get('gains', 'paper')
    gamma_a = float(o.get('gamma_a', 1000.0))
    if source == 'paper':
        gains = ObserverGains(gamma_a=gamma_a)
    elif source == 'lmi':
        d = design(LMIInputs.for_arm(arm, N, gamma=float(o.get('lmi_gamma', 0.5))))
        gains = ObserverGains(L=d.L, Ra=d.Ra, gamma_a=gamma_a)
    else:
        L, Ra = load_gains(source)
        gains = ObserverGains(L=L, Ra=Ra, gamma_a=gamma_a)
    return FaultObserver(arm, N, gains, fmax=float(o.get('fmax', 50.0)),
                         threshold=float(o.get('threshold', 1.0)),
                         hold_time=float(o.get('hold_time', 0.1)),
                         max_substep=float(o.get('max_substep', 1e-3)),
                         input_step=float(o.get('input_step', 1.0 / scn['rates']['physics'])))


def simulate(scn: Scenario, progress=None, record_predictions: bool = False) -> SimResult:
    """Run the scenario; `progress(fraction)` is called about every 5 % of plant time.

    record_predictions: keep every predicted state with the time it is for, as
    extras['predictions'] rows (t_act, q1, q2, qdot1, qdot2), to check against the truth.
    """
    arm = TwoLinkArm()
    plant = build_plant(scn, arm)
    rates = scn['rates']
    h = plant.h
    pub_every = int(round(rates['physics'] / rates['publish']))
    ctl_every = int(round(rates['physics'] / rates['control']))
    steps = int(round(scn['duration'] * rates['physics']))
    net = scn['network']
    line = DelayLine(delay=net['delay'], jitter=net['jitter'],
                     drop_probability=net['drop_probability'], seed=scn['seed'],
                     max_queue=default_max_queue(net['delay'], net['jitter'], rates['publish']))
    c = scn['controller']
    law = make_law(c['type'], arm, plant.N, c['gains'], c['feedforward'], c['fault_compensation'])
    use_predictor = c['delay_compensation'] == 'predictor'
    # an oracle knows f as it happens; the observer's estimate is td old when it arrives
    predictor = make_predictor(c['predictor'], arm, plant.N, h=h,
                               horizon=net['delay'] + net['jitter'] + 1.0,
                               fault_history='latest' if scn['fault_estimate'] == 'observer'
                               else 'recorded')
    latency = c['command_latency']
    traj = SinusoidalTrajectory()
    loop = DelayCompensatedLaw(law, predictor, traj, latency, use_predictor)
    p = plant.N.shape[1]
    oracle = scn['fault_estimate'] == 'oracle'
    observer = make_observer(scn, arm, plant.N) if scn['fault_estimate'] == 'observer' else None
    est_t, est_f = [], []
    rate_est = (FaultRateEstimator(p, c['fault_rate_window'], c['fault_rate_limit'])
                if observer is not None and c['fault_extrapolation'] else None)
    f_rate = None

    n_out = steps // pub_every
    out_t = np.empty(n_out)
    out_q = np.empty((n_out, 2))
    out_qdot = np.empty((n_out, 2))
    out_qd = np.empty((n_out, 2))
    out_u = np.empty((n_out, 2))
    out_f = np.empty((n_out, 2))
    out_fhat = np.empty((n_out, p))
    predictions = []
    latest = None  # (t_sample, x_sample, u_sample)
    pending = None  # the command computed at t_k, acting from t_k+1
    f_hat = np.zeros(p)
    threshold = scn['divergence']['tracking_error']
    diverged_at = None
    next_progress = 0.05
    wall0 = time.perf_counter()
    j = 0
    for k in range(steps):
        t = k * h
        if k % pub_every == 0:
            u_held = plant.held_torque()
            x = plant.x
            qd = traj.sample(t)[0]
            out_t[j], out_q[j], out_qdot[j], out_qd[j] = t, x[:2], x[2:], qd
            out_u[j], out_f[j], out_fhat[j] = u_held, plant.fault_torque(t), f_hat
            j += 1
            if not (np.all(np.isfinite(x)) and np.max(np.abs(qd - x[:2])) <= threshold):
                diverged_at = t
                break
            line.push((t, x.copy(), u_held), t)
        for sample in line.pop_due(t):
            latest = sample
            if observer is not None:
                # the observer runs in the delayed frame: its estimate refers to the sample
                f_hat = observer.update(sample[0], sample[1][:2], sample[2]).copy()
                if rate_est is not None:
                    f_rate = rate_est.update(sample[0], f_hat)
                est_t.append(sample[0])
                est_f.append(f_hat)
        if k % ctl_every == 0 and latest is not None:
            if oracle:
                # the true fault in the frame of the state the law acts on
                f_hat = plant.fault(t + latency if use_predictor else latest[0])
            tick = loop.command(t, *latest, f_hat, f_rate)
            if record_predictions and use_predictor:
                predictions.append((tick.t_act, *tick.x_law))
            u = tick.u
            pending = u
        plant.step()
        if pending is not None:
            plant.set_command(pending)
            pending = None
        if progress is not None and k >= next_progress * steps:
            progress(k / steps)
            next_progress += 0.05
    wall = time.perf_counter() - wall0
    sl = slice(0, j)
    return SimResult(scn, out_t[sl], out_q[sl], out_qdot[sl], out_qd[sl], out_u[sl], out_f[sl],
                     out_fhat[sl], diverged_at, wall,
                     extras={'reanchors': getattr(predictor, 'reanchors', 0),
                             'estimate_t': np.array(est_t),
                             'estimate_f': np.array(est_f).reshape(-1, p),
                             'fault_onset': None if observer is None
                             else observer.detection.first_onset,
                             'predictions': np.array(predictions).reshape(-1, 5)})
