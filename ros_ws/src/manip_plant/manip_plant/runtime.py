"""The plant's whole behaviour, ROS-free: the simulator built from its parameters, what is due
at each physics step (sample, truth), the run policy (duration, safety stop), pacing, the
lockstep round, and the typed run status.

plant_node turns emissions into messages and clocks into calls. Times are float seconds of
plant time.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ftc_common.command_grid import act_instant
from manip_model import ModelError, TwoLinkArm

from .faults import BoundedDisturbance, ZeroDisturbance, fault_case
from .plant import PlantSimulator, steps_per
from .sensors import JointSensors

MAX_COMMAND_OFFSET = 1.0  # [s] timed commands: how far from plant time a stamp may be

@dataclass
class Emission:
    """What the plant publishes at step k (before taking it)."""

    k: int
    t: float
    sample: tuple[np.ndarray, np.ndarray] | None  # (x as measured, the torque held over
    fault: np.ndarray | None                       # the step)
    disturbance: np.ndarray | None
    true_state: np.ndarray | None = None  # x itself, with the sample, when the sensors
                                          # are not exact


@dataclass
class RunStatus:
    """How a run stands or ended: what the runner and the report read (run_status_file).
    state: starting, running, completed, safety_stop or interrupted."""

    state: str
    plant_time_s: float
    reason: str
    q: list
    energy_j: float
    steps: int
    commands_accepted: int
    commands_rejected: int
    saturated_steps: int
    timeout_steps: int
    lockstep_rounds: int
    unexpected_commands: int
    timeout_episodes: list   # [onset, last command before it] [s of plant time] each

    def to_dict(self) -> dict:
        return asdict(self)


class PlantRuntime:
    """Built from a resolved parameter set (manip_plant.params.SPEC)."""

    def __init__(self, p: dict) -> None:
        self.decimation = steps_per(p['publish_rate'], p['physics_rate'], 'publish_rate')
        self.truth_decimation = steps_per(p['truth_rate'], p['physics_rate'], 'truth_rate')
        try:
            arm = TwoLinkArm(l1=p['l1'], l2=p['l2'], m1=p['m1'], m2=p['m2'], g=p['gravity'],
                             viscous=p['viscous_friction'], coulomb=p['coulomb_friction'],
                             coulomb_velocity=p['coulomb_velocity'])
            fault = fault_case(p['fault_case'], p['fault_case3_form'], p['fault_scale'],
                               p['fault_time_shift'])
            if len(p['fault_distribution']) != 2 * fault.dim:
                raise ModelError(f'fault_distribution must have {2 * fault.dim} values (2 x p, '
                                 'row-major)')
            self.has_disturbance = p['disturbance_bound'] > 0.0
            disturbance = (BoundedDisturbance(p['disturbance_bound'], seed=p['disturbance_seed'])
                           if self.has_disturbance else ZeroDisturbance())
            self.sim = PlantSimulator(
                arm=arm, fault=fault, disturbance=disturbance,
                N=np.reshape(p['fault_distribution'], (2, -1)), D=np.eye(2),
                physics_rate=p['physics_rate'],
                x0=np.concatenate([p['initial_position'], p['initial_velocity']]),
                effort_limit=p['effort_limit'], command_limit=p['command_limit'],
                command_timeout=p['command_timeout'],
                timeout_policy=p['timeout_policy'], timeout_damping=p['timeout_damping'],
                timeout_stiffness=p['timeout_stiffness'], command_rate=p['command_rate'],
                payload_mass=p['payload_mass'], payload_time=p['payload_time'])
        except ModelError as exc:
            raise ValueError(f'invalid plant parameter: {exc}') from exc
        period = self.sim.command_period
        if p['lockstep'] and period > 1 and self.decimation % period:
            # a round's answer is taken at the step after its sample: that must be a command step
            raise ValueError(f"invalid plant parameter: lockstep needs command_rate "
                             f"{p['command_rate']:g} to divide publish_rate "
                             f"{p['publish_rate']:g} (or 0)")
        self.timed_commands, self.command_transit = p['timed_commands'], p['command_transit']
        if self.timed_commands and not period:
            raise ValueError('invalid plant parameter: timed_commands needs command_rate > 0 '
                             '(the instants it applies commands at)')
        self.sensors = JointSensors(p['position_resolution'], p['velocity_noise'],
                                    p['sensor_seed'])
        self.duration = p['duration']
        self.velocity_limit = p['safety_velocity_limit']
        self.state = 'starting'
        self.reason = ''
        self.lockstep_rounds = 0
        self.unexpected_commands = 0
        self.max_lag_steps = 0

    @property
    def finished(self) -> bool:
        return self.state in ('completed', 'safety_stop', 'interrupted')

    # -- one step -----------------------------------------------------------------------
    def emission(self) -> Emission | None:
        """What is due at the current step, before it is taken: the sample (state and the
        torque held over the step) every `decimation` steps, the truth topics every
        `truth_decimation`."""
        sim = self.sim
        k = sim.counters.steps
        sample_due = k % self.decimation == 0
        truth_due = k % self.truth_decimation == 0
        if not (sample_due or truth_due):
            return None
        t = sim.t
        sample = true_state = None
        if sample_due:
            exact = self.sensors.exact
            sample = (sim.x if exact else self.sensors.read(sim.x), sim.held_torque())
            true_state = None if exact else sim.x.copy()
        return Emission(
            k, t, sample, sim.fault_torque(t) if truth_due else None,
            sim.disturbance_torque(t) if truth_due and self.has_disturbance else None,
            true_state)

    def step(self) -> None:
        """One physics step, then the run policy: a joint speed beyond the safety limit stops
        the run (a diverging loop), as does reaching the duration."""
        sim = self.sim
        sim.step()
        self.state = 'running'
        if self.velocity_limit > 0.0 and not np.all(np.abs(sim.x[2:]) <= self.velocity_limit):
            self.state = 'safety_stop'
            self.reason = (f'safety stop: joint speed {np.round(sim.x[2:], 1).tolist()} rad/s '
                           f'beyond {self.velocity_limit:g} at t = {sim.t:.3f} s')
        elif self.duration > 0.0 and sim.t >= self.duration - 0.5 * sim.h:
            self.state = 'completed'

    def set_command(self, torques) -> str | None:
        return self.sim.set_command(torques)

    def set_timed_command(self, torques, tick_time: float) -> str | None:
        """The stamped command of a tick at `tick_time` [s of plant time], applied at the
        instant its controller predicted (ftc_common.command_grid.act_instant, with the
        controller's offset of one physics step and command_transit); the reason it was
        rejected, or None. A stamp more than MAX_COMMAND_OFFSET from plant time is rejected
        (ahead, it would wait that long; behind, it is not a tick of this run)."""
        instant = act_instant(tick_time, 1.0 / self.sim.command_rate, self.sim.h,
                              self.command_transit)
        if not abs(instant - self.sim.t) <= MAX_COMMAND_OFFSET:
            return self.sim.reject_command(
                f'stamp {tick_time:.3f} s is more than {MAX_COMMAND_OFFSET:g} s from plant '
                f'time {self.sim.t:.3f} s')
        return self.sim.set_command(torques, not_before=instant)

    # -- lockstep -----------------------------------------------------------------------
    def lockstep_round(self, effort, emit, on_rejected) -> None:
        """The answer for the awaited sample: `decimation` physics steps; the answer acts from
        the next physics step (as in the reference simulation). `emit(Emission)` is called for
        what is due at the steps inside the round, `on_rejected(reason)` for a bad command."""
        self.lockstep_rounds += 1
        for i in range(self.decimation):
            if i > 0:
                e = self.emission()
                if e is not None:
                    emit(e)
            self.step()
            if i == 0 and len(effort):
                reason = self.set_command(effort)
                if reason is not None:
                    on_rejected(reason)
            if self.finished:
                return

    # -- pacing -------------------------------------------------------------------------
    # -- status -------------------------------------------------------------------------
    def interrupt(self) -> None:
        if not self.finished:
            self.state = 'interrupted'

    def status(self) -> RunStatus:
        sim, c = self.sim, self.sim.counters
        return RunStatus(self.state, round(sim.t, 9), self.reason, np.round(sim.x[:2], 6).tolist(),
                         float(sim.arm.energy(sim.x[:2], sim.x[2:]))
                         if np.all(np.isfinite(sim.x)) else math.nan,
                         c.steps, c.commands_accepted, c.commands_rejected, c.saturated_steps,
                         c.timeout_steps, self.lockstep_rounds, self.unexpected_commands,
                         [list(e) for e in sim.timeout_episodes])

    def health(self, controller_dead: bool) -> tuple[int, str, dict]:
        """(level 0 OK / 1 WARN, message, values) of the plant's /diagnostics status, given
        whether its command publisher's liveliness was lost."""
        sim, c = self.sim, self.sim.counters
        if controller_dead:
            level, message = 1, 'controller not alive (no live command publisher)' + (
                f'; command timeout: {sim.timeout_policy}' if sim.in_timeout else '')
        elif c.commands_rejected or sim.in_timeout:
            level, message = 1, ('command timeout: ' + sim.timeout_policy if sim.in_timeout
                                 else f'rejected commands: {c.last_reject_reason}')
        else:
            level, message = 0, 'running'
        return level, message, {
            'plant_time': sim.t, 'steps': c.steps,
            'commands_accepted': c.commands_accepted, 'commands_rejected': c.commands_rejected,
            'commands_superseded': c.commands_superseded, 'commands_late': c.commands_late,
            'last_reject_reason': c.last_reject_reason, 'saturated_steps': c.saturated_steps,
            'timeout_steps': c.timeout_steps, 'in_timeout': sim.in_timeout,
            'max_lag_steps': self.max_lag_steps, 'rounds': self.lockstep_rounds,
            'unexpected_commands': self.unexpected_commands, 'stopped_reason': self.reason,
            'run_state': self.state}

    def summary(self) -> str:
        """The run's closing line: state, time, pose, energy and the counters."""
        s = self.status()
        return (f'plant {s.state} at t = {s.plant_time_s:.3f} s: q = '
                f'{np.round(s.q, 4).tolist()} rad, energy {s.energy_j:.3f} J; '
                f'{s.commands_accepted} commands, {s.commands_rejected} rejected, '
                f'{s.saturated_steps} saturated steps, {s.timeout_steps} timeout steps, '
                f'worst lag {self.max_lag_steps} steps')
