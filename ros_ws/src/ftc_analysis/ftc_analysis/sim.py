"""The reference simulation: the four components' runtimes (the same ones the ROS nodes
run: manip_plant.runtime, netdelay_relay.runtime, fault_observer.runtime,
ftc_controller.runtime), built from the same parameters (ftc_analysis.components), composed on
one fixed time grid without middleware.

Timing, as in the lockstep graph (ftc_common.lockstep): at each physics step t_k the plant
emits what is due (its sample: state and the torque it holds for [t_k, t_k+1); the true
fault); the relay releases what is due by t_k and the observer takes each released sample;
at a control tick the controller computes from the newest released sample and its estimate,
and the plant applies the command from the next step on (one physics step of actuation
latency). Stamps are integer nanoseconds as on the wire, so a lockstep run of the graph and
this loop compute the same numbers.
"""
from __future__ import annotations

import time

import numpy as np

from fault_observer.model_change import as_record
from fault_observer.runtime import ObserverRuntime
from ftc_common.stamps import seconds_to_ns
from ftc_controller.runtime import ControllerRuntime
from manip_plant.runtime import PlantRuntime
from netdelay_relay.runtime import RelayRuntime

from .components import component_parameters
from .result import SimResult
from .scenario import Scenario

__all__ = ['SimResult', 'simulate']


def simulate(scn: Scenario, progress=None, record_predictions: bool = False,
             command_lateness=None, fast: bool | None = None) -> SimResult:
    """Run the scenario; `progress(fraction)` is called about every 5 % of plant time.

    The run ends at the scenario's duration or at the plant's safety stop; `diverged_at` is
    the first sample time at which |q_des - q| exceeded divergence.tracking_error (the
    controller then stops commanding, as in the graph).
    record_predictions: keep every predicted state with the time it is for, as
    extras['predictions'] rows (t_act, q1, q2, dq1, dq2), to check against the truth.
    extras['commands']: rows (tick time, u1, u2) of every command sent.
    command_lateness: a model of a loaded machine's late commands, for studies and tests of
    the wall clock (not a scenario key: the graph has the real thing): a callable
    `(tick index) -> physics steps` by which that tick's command reaches the plant after the
    step it would reach it on the grid; commands keep their order.
    fast: run the compiled loop (ftc_analysis.fastloop), which computes the same numbers to
    the bit, some 20x faster; None (the default) = when it runs the scenario, True = or say
    why not (ValueError), False = this interpreted loop. A plugin law's compiled torque that
    fails in the compiled loop (fastloop.PluginTorqueError) sends the run to this loop.
    """
    params = component_parameters(scn)
    plant = PlantRuntime(params['plant'])
    # on one grid the arrival time is the stamp: the relay's header_stamp reading
    relay = RelayRuntime({**params['relay'], 'reference_time': 'arrival', 'lockstep': False})
    source = scn['fault_estimate']
    observer = ObserverRuntime(params['fault_observer']) if source == 'observer' else None
    ctl = ControllerRuntime(params['ftc_controller'])
    if fast is not False:
        from .fastloop import FastLoop
        loop = FastLoop(scn, params, plant, relay, observer, ctl, record_predictions)
        if command_lateness is not None and loop.reason is None:
            loop.reason = 'the compiled loop does not model late commands'
        if loop.reason is None:
            from .fastloop import PluginTorqueError
            try:
                return loop.run(progress)
            except PluginTorqueError:
                if fast:
                    raise
                # the runtimes' state is the failed run's: the interpreted loop starts afresh
                return simulate(scn, progress, record_predictions, command_lateness, fast=False)
        if fast:
            raise ValueError(loop.reason)
    sim, N = plant.sim, plant.sim.N
    ctl_every = int(round(scn['rates']['physics'] / scn['rates']['control']))
    steps = int(round(scn['duration'] * scn['rates']['physics']))
    traj = ctl.trajectory
    threshold = scn['divergence']['tracking_error']
    use_predictor = params['ftc_controller']['delay_compensation'] == 'predictor'

    n_out = steps // plant.decimation + 1
    out = {k: np.empty((n_out, 2)) for k in ('q', 'dq', 'q_des', 'u', 'f')}
    out_t = np.empty(n_out)
    out_fhat = np.empty((n_out, N.shape[1]))
    # what /joint_states carried, when the sensors are not exact (q, dq are the truth)
    measured = None if plant.sensors.exact else np.empty((n_out, 4))
    est_t, est_f, predictions, commands, theta = [], [], [], [], []
    diverged_at = None
    next_progress = 0.05
    wall0 = time.perf_counter()
    j = 0
    in_transit: list[tuple[int, np.ndarray]] = []  # (step it reaches the plant, command)
    for k in range(steps):
        e = plant.emission()
        if e is not None:
            stamp_ns = seconds_to_ns(e.t)
            if e.sample is not None:
                x, held = e.sample  # as measured
                truth = x if e.true_state is None else e.true_state
                q_des = traj.sample(e.t)[0]
                out_t[j] = e.t
                out['q'][j], out['dq'][j], out['q_des'][j] = truth[:2], truth[2:], q_des
                if measured is not None:
                    measured[j] = x
                out['u'][j], out['f'][j], out_fhat[j] = held, sim.fault_torque(e.t), ctl.f_hat
                j += 1
                if diverged_at is None and not np.max(np.abs(q_des - truth[:2])) <= threshold:
                    diverged_at = e.t
                sec, nanosec = divmod(stamp_ns, 1_000_000_000)
                relay.push((stamp_ns, x.copy(), held), sec + nanosec * 1e-9)
            if e.fault is not None and source in ('oracle', 'delayed_oracle'):
                ctl.on_fault_torque(stamp_ns, e.fault)
        tick_ns = seconds_to_ns(sim.t)
        for s_ns, x_s, u_s in relay.pop_due(tick_ns * 1e-9):
            ctl.on_sample(s_ns, x_s, u_s, tick_ns * 1e-9)
            if observer is not None:
                # the observer runs in the delayed frame: its estimate refers to the sample
                observer.on_sample(s_ns * 1e-9, x_s, u_s)
                f_hat = observer.observer.f_hat
                ctl.on_fault_torque(s_ns, N @ f_hat)
                est_t.append(s_ns * 1e-9)
                est_f.append(f_hat.copy())
                if observer.identifier is not None:
                    ctl.on_model(s_ns, observer.theta)
                    theta.append(observer.theta)
        command = None
        if k % ctl_every == 0:
            now = tick_ns * 1e-9
            outcome = ctl.tick(now, now)
            command = outcome.u
            if command is not None:
                commands.append((now, command[0], command[1]))
            if record_predictions and use_predictor and command is not None:
                predictions.append((outcome.tick.t_act, *outcome.tick.x_law))
        plant.step()
        if command is not None and command_lateness is not None:
            due = k + int(command_lateness(k // ctl_every))
            in_transit.append((max(due, in_transit[-1][0]) if in_transit else due, command))
            command = None
        while in_transit and in_transit[0][0] <= k:
            plant.set_command(in_transit.pop(0)[1])
        if command is not None:
            plant.set_command(command)
        if plant.finished:
            break
        if progress is not None and k >= next_progress * steps:
            progress(k / steps)
            next_progress += 0.05
    wall = time.perf_counter() - wall0
    if plant.state == 'safety_stop' and diverged_at is None:
        diverged_at = sim.t  # a safety stop counts as divergence, as in the report
    sl = slice(0, j)
    return SimResult(scn, out_t[sl], out['q'][sl], out['dq'][sl], out['q_des'][sl],
                     out['u'][sl], out['f'][sl], out_fhat[sl], diverged_at, wall,
                     extras={'reanchors': getattr(ctl.predictor, 'reanchors', 0),
                             'estimate_t': np.array(est_t),
                             'estimate_f': np.array(est_f).reshape(-1, N.shape[1]),
                             'jumps': 0 if observer is None else observer.counters['jumps'],
                             'fault_onset': None if observer is None
                             else observer.observer.detection.first_onset,
                             'predictions': np.array(predictions).reshape(-1, 5),
                             'commands': np.array(commands).reshape(-1, 3),
                             'stopped': plant.reason,
                             # the learned model at each estimate (model.learn)
                             **({'theta': np.array(theta)} if theta else {}),
                             # the observer's step diagnoses (fault_observer.model_change)
                             **({} if observer is None or observer.identifier is None else
                                {'diagnoses': [as_record(d) for d in observer.diagnoses]}),
                             **({} if measured is None else {'measured': measured[sl]})})
