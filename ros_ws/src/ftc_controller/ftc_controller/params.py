"""The controller's parameters, once (ftc_common.paramspec): declarations, config, docs/parameters.md."""
from __future__ import annotations

from ftc_common.command_grid import COMMAND_TRANSIT
from ftc_common.model_arm import model_arm_params
from ftc_common.paramspec import Param, Spec, of_length
from manip_plant.params import SPEC as PLANT_SPEC

from .laws import FEEDFORWARDS
from .registry import CONTROLLERS, LAW_GAINS as GAINS
from .predictor import PREDICTORS

DELAY_COMPENSATIONS = ('none', 'predictor')
FAULT_SOURCES = ('zero', 'oracle', 'observer', 'delayed_oracle')
# sources whose estimate refers to the delayed sample's time (the delayed frame)
DELAYED_FRAME_SOURCES = ('observer', 'delayed_oracle')
MODEL_SOURCES = ('parameters', 'observer')
BIG = 1e9

SPEC = Spec('ftc_controller', (
    Param('controller', 'pdsmc', 'the law: pdsmc (eqs. 27-32), pd_comp (eq. 22), or one '
          "another package declares (entry point group 'ftc_controller.laws')",
          choices=CONTROLLERS),
    Param('feedforward', 'corrected',
          "pd_comp: 'corrected' M(q) ddq_des or 'printed' M(q) dq_des", choices=FEEDFORWARDS),
    Param('fault_compensation', True, 'subtract N f_hat'),
    Param('delay_compensation', 'predictor',
          "'none' (the printed scheme: q_des(t) against q(t - td)) or 'predictor'",
          choices=DELAY_COMPENSATIONS),
    Param('predictor', 'incremental',
          'incremental (O(1) per tick) or exact (re-integrates the horizon)',
          choices=PREDICTORS),
    Param('command_latency', 0.001, 'from a control tick until its command acts (with '
          "command_grid: the plant's offset, one physics step after each grid instant)", 's',
          0.0, 1.0),
    Param('command_grid', False, 'the plant takes commands on the control grid only '
          '(manip_plant command_rate = control_rate): a tick off the grid (the wall clock) '
          'predicts to the first command instant k / control_rate + command_latency that its '
          'command, command_transit later, can still make'),
    Param('command_transit', COMMAND_TRANSIT, 'command_grid: how long a command takes to '
          "reach the plant (a plant with timed_commands must have the same)", 's', 0.0, 1.0),
    Param('timed_commands', False, "command_grid, wall clock: the plant applies each stamped "
          "command at its tick's instant (manip_plant timed_commands); a tick whose instant "
          "has its command already is then the next period's, computed early (ticks follow "
          "the samples' jittered arrival: two can fall before one instant, none before the "
          "next)"),
    Param('control_rate', 1000.0, 'command rate', 'Hz', 1.0, 1e5),
    Param('predictor_step', 0.001, 'longest RK4 step of the predictor (the physics step)', 's',
          1e-5, 0.1),
    Param('fault_extrapolation', True,
          'carry f_hat by its least-squares slope: with the predictor to when the command '
          'acts (the observer\'s and the delayed oracle\'s from their sample\'s time, the '
          'oracle\'s from its stamp, a hop old on the wall clock); without, the oracle\'s to '
          'the tick'),
    Param('fault_rate_window', 0.5, 'window of the f_hat slope', 's', 1e-3, 60.0),
    Param('fault_rate_limit', 5.0, 'bound of the f_hat slope', '1/s', 0.0, 1e6),
    Param('fault_jump_threshold', 1.0,
          'an estimate this far from the slope line through its window is a jump, not a '
          'ramp: the slope window restarts there', 'N m', 1e-6, 1e9),
    Param('lockstep', False,
          "sim time: one tick per ready(k) of the relay (the plant's tick k), computed once "
          'the sample it names and that sample\'s estimate arrived (ftc_common.lockstep)'),
    Param('lockstep_timeout', 5.0,
          "lockstep: wall time to wait for a tick's inputs (its ready(k), or once /clock is "
          'past the last tick, the sample and estimate it names) before computing without '
          'them (counted as a stall)', 's', 0.01, 3600.0),
    Param('effort_limit', PLANT_SPEC['effort_limit'].default,
          "the plant's torque saturation: commands are clipped to it, so the predictor "
          'integrates the torque the plant applies', 'N m', 1e-6, 1e9),
    Param('divergence_threshold', 0.0,
          'stop commanding when |q_des - q| of a sample exceeds this; 0 = never', 'rad',
          0.0, 1e6),
    Param('divergence_grace', 0.0,
          'the divergence check waits this long after commands (re)start: on the wall clock a '
          '(re)started controller, or one back from stale inputs, begins far from the '
          'trajectory (ftc-run --wall-clock: 2 s)', 's', 0.0, 3600.0),
    Param('rejoin_time', 0.0,
          'when commands (re)start, the reference joins the trajectory from the sampled state '
          'over this long (a quintic matching position and velocity) instead of demanding a '
          'step back onto it after an outage; 0 = off (the paper loop; ftc-run --wall-clock: '
          '2 s)', 's', 0.0, 60.0),
    Param('max_horizon', 2.0,
          'longest prediction; a sample older than this (or from the future) is not used',
          's', 1e-3, 60.0),
    Param('max_stamp_offset', 10.0,
          'a sample stamped further than this from the clock (future or past) is dropped and '
          'counted, never adopted', 's', 1e-3, 1e10, read_only=False,
          live='max_stamp_offset'),
    Param('origin_wait', 2.0,
          "time_origin < 0: no command until the plant's origin is heard, for at most this "
          'long after the first sample (then that sample is taken as plant time 0): a '
          'restarted controller must not track a shifted trajectory', 's', 0.0, 3600.0),
    Param('max_future_stamp', 0.1,
          'a sample stamped ahead of the clock by more than this is dropped and counted (data '
          'travel forward in time: this covers clock skew between hosts and one sample period '
          'of the sim clock)', 's', 1e-6, 1e10, read_only=False, live='max_future_stamp'),
    Param('estimate_timeout', 0.5,
          'an estimate older than the newest sample by more than this (or whose writer is '
          'dead) is stale: the law then applies stale_estimate_policy and says so on '
          '/diagnostics (WARN)', 's', 1e-3, 1e6, read_only=False, live='estimate_timeout'),
    Param('stale_estimate_policy', 'hold',
          'with a stale estimate: hold = compensate the last estimate carried by its slope '
          '(within stale_carry_bound; decaying after stale_hold_time), and let a returning '
          'one take over along estimate_takeover_time (a fault persists: with its observer '
          "killed on case 3's ramp, compensating nothing lost 6.1 rad); zero = compensate "
          'nothing (ftc_controller.estimate_hold)', choices=('hold', 'zero'),
          read_only=False, live='stale_estimate_policy'),
    Param('stale_carry_bound', 5.0,
          'hold: the largest change of a stale estimate carried by its slope', 'N m', 0.0,
          1e6),
    Param('stale_hold_time', 30.0,
          'hold: a stale estimate older than this decays towards zero', 's', 0.0, 1e6),
    Param('stale_decay_time', 30.0, 'hold: the time constant of that decay', 's', 1e-3,
          1e9),
    Param('estimate_takeover_tolerance', 1.0,
          'hold: a returning estimate is taken once within this of the held one (a restarted '
          'observer starts from f_hat = 0 and converges) ...', 'N m', 0.0, 1e6),
    Param('estimate_takeover_wait', 5.0, '... or after this long at most', 's', 0.0, 3600.0),
    Param('estimate_takeover_time', 2.0,
          'hold: then it takes over from the held one along a smoothstep of this length (no '
          'step in the command); 0 = at once', 's', 0.0, 3600.0),
    Param('stale_timeout', 0.1, 'no delayed sample for this long -> publish nothing', 's',
          1e-4, 3600.0, read_only=False, live='stale_timeout'),
    Param('fault_estimate_source', 'zero',
          "'observer' (/fault_observer/fault_estimate), 'zero', 'oracle' (the plant's true "
          "fault as it happens; labelled as such in diagnostics) or 'delayed_oracle' (the true "
          'fault at the time of the newest delayed sample and nothing later: the information '
          'limit of any estimator on td-late data)', choices=FAULT_SOURCES),
    Param('time_origin', 0.0,
          "ROS time of plant time 0 (sim time: 0); < 0: the plant's announced origin "
          '(/plant/origin), or until it is heard the stamp of the first sample', 's',
          -1.0, 1e10),
    Param('trajectory_amplitude', [5.4, 3.6], 'q_des amplitudes', 'rad',
          check=of_length(2)),
    Param('trajectory_omega', [0.3, 0.2], 'q_des frequencies', 'rad/s', check=of_length(2)),
    Param('fault_distribution', [1.0, 1.0], 'N, 2 x p row-major'),
    Param('joint_names', ['joint1', 'joint2'], 'joints in the JointState',
          check=of_length(2)),
    Param('input_topic', '/joint_states_delayed', 'delayed joint states'),
    *model_arm_params(),
    Param('model_source', 'parameters',
          "the arm model of the law and the predictor: 'parameters' (the model_* ones, "
          "fixed) or 'observer' (learned: /fault_observer/model, from the observer's "
          'learn_model; the model_* ones until the first)', choices=MODEL_SOURCES),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
    *(Param(f'{law}.{g}', v, f'{g} of {law} (diagonal), used when controller is {law}',
            check=of_length(2))
      for law, gains in GAINS.items() for g, v in gains.items()),
))


def law_gains(values: dict) -> dict:
    """The gains of the chosen law from a resolved parameter set."""
    kind = values['controller']
    return {g: list(values[f'{kind}.{g}']) for g in GAINS[kind]}
