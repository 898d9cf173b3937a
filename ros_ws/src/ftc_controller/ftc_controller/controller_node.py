"""controller_node: the fault-tolerant controller on the delayed joint states.

Subscribes the delayed JointState (`input_topic`) and the fault estimate (the observer's, or
the plant's true fault for oracle experiments); publishes /ftc_controller/commands
(std_msgs/Float64MultiArray, 2 torques [N m]) at `control_rate`, and each command once more
with the tick time it was computed for on /ftc_controller/command_stamped (sensor_msgs/
JointState, effort; empty effort = no command at that tick).

Lockstep (`lockstep: true`, sim time): no timer; one tick per /clock message, computed once
the delayed sample due at that tick (stamp <= t - lockstep_delay) and its fault estimate have
arrived, so the run does not depend on how fast the machine is. The plant waits for the
stamped command before it steps on. The laws and the predictor are in ftc_controller.laws /
.predictor / .loop.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.diagnostics import ERROR, OK, WARN, DiagnosticsPublisher, status
from ftc_common.joint_state import parse_joint_state
from ftc_common.params import declare
from ftc_common.qos import STATE_QOS
from ftc_common.spin import run_node
from ftc_common.stamps import ns_to_stamp, seconds_to_ns, stamp_to_ns
from manip_model import ModelError, SinusoidalTrajectory, TwoLinkArm

from .fault_rate import FaultRateEstimator
from .laws import CONTROLLERS, FEEDFORWARDS, make_law
from .loop import DelayCompensatedLaw
from .predictor import PREDICTORS, HorizonError, make_predictor

DELAY_COMPENSATIONS = ('none', 'predictor')
FAULT_SOURCES = ('zero', 'oracle', 'observer')
GAINS = {'pd_comp': {'KP': [30.0, 30.0], 'KD': [20.0, 20.0], 'Kk': [15.0, 15.0]},
         'pdsmc': {'KP': [20.0, 30.0], 'KD': [5.0, 10.0], 'c': [3.0, 3.0], 'Ks': [3.0, 5.0]}}


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('ftc_controller', **kwargs)
        kind = declare(self, 'controller', 'pdsmc', 'pdsmc (eqs. 27-32) or pd_comp (eq. 22)',
                       read_only=True, additional_constraints=f'one of {CONTROLLERS}')
        ff = declare(self, 'feedforward', 'corrected',
                     "pd_comp: 'corrected' M qd_ddot or 'printed' M qd_dot", read_only=True)
        comp = declare(self, 'fault_compensation', True, 'subtract N f_hat', read_only=True)
        self._delay_comp = declare(self, 'delay_compensation', 'predictor',
                                   "'none' (the printed scheme) or 'predictor'", read_only=True)
        pred_kind = declare(self, 'predictor', 'incremental', 'incremental or exact',
                            read_only=True)
        self._latency = declare(self, 'command_latency', 0.001,
                                'time from a control tick until its command acts [s]',
                                read_only=True, min_value=0.0, max_value=1.0)
        rate = declare(self, 'control_rate', 1000.0, 'command rate [Hz]', read_only=True,
                       min_value=1.0, max_value=1e5)
        pred_step = declare(self, 'predictor_step', 0.001,
                            'longest RK4 step of the predictor [s] (the plant physics step)',
                            read_only=True, min_value=1e-5, max_value=0.1)
        self._extrapolate = declare(
            self, 'fault_extrapolation', True,
            'observer estimate: carry f_hat across the delay by its least-squares slope',
            read_only=True)
        rate_window = declare(self, 'fault_rate_window', 0.5,
                              'window of the f_hat slope [s]', read_only=True, min_value=1e-3,
                              max_value=60.0)
        rate_limit = declare(self, 'fault_rate_limit', 5.0, 'bound of the f_hat slope [1/s]',
                             read_only=True, min_value=0.0, max_value=1e6)
        self._lockstep = declare(self, 'lockstep', False,
                                 'sim time: one tick per /clock message, once its inputs are in',
                                 read_only=True)
        self._lockstep_delay_ns = seconds_to_ns(declare(
            self, 'lockstep_delay', 0.0, 'lockstep: the network delay td [s]; the sample '
            'stamped t - td (on the control grid) is awaited at tick t', read_only=True,
            min_value=0.0, max_value=60.0))
        self._lockstep_timeout = declare(
            self, 'lockstep_timeout', 5.0, 'lockstep: wall time to wait for a tick\'s inputs '
            'before computing without them (counted as a stall) [s]', read_only=True,
            min_value=0.01, max_value=3600.0)
        self._divergence = declare(
            self, 'divergence_threshold', 0.0, 'stop commanding when |qd - q| of a sample '
            'exceeds this [rad]; 0 = never', read_only=True, min_value=0.0, max_value=1e6)
        max_horizon = declare(self, 'max_horizon', 2.0,
                              'longest prediction [s]; a sample older than this (or from the '
                              'future) is not used', read_only=True, min_value=1e-3,
                              max_value=60.0)
        self._stale = declare(self, 'stale_timeout', 0.1,
                              'no delayed sample for this long [s] -> publish nothing',
                              min_value=1e-4, max_value=3600.0)
        self._fault_source = declare(self, 'fault_estimate_source', 'zero',
                                     "'observer' (/fault_observer/fault_estimate), 'zero', or "
                                     "'oracle' (the plant's true fault; labelled as such in "
                                     'diagnostics)', read_only=True)
        self._origin = declare(self, 'time_origin', 0.0,
                               'ROS time [s] of plant time 0 (sim time: 0); < 0: the stamp '
                               'of the first sample', read_only=True, min_value=-1.0,
                               max_value=1e10)
        amplitude = declare(self, 'trajectory_amplitude', [5.4, 3.6], 'qd amplitudes [rad]',
                            read_only=True)
        omega = declare(self, 'trajectory_omega', [0.3, 0.2], 'qd frequencies [rad/s]',
                        read_only=True)
        N = declare(self, 'fault_distribution', [1.0, 1.0], 'N, 2 x p row-major',
                    read_only=True)
        self._names = list(declare(self, 'joint_names', ['joint1', 'joint2'],
                                   'joints in the JointState', read_only=True))
        period = declare(self, 'diagnostics_period', 1.0, '/diagnostics period [s]',
                         read_only=True, min_value=0.01, max_value=3600.0)
        for name, value, allowed in (('controller', kind, CONTROLLERS),
                                     ('feedforward', ff, FEEDFORWARDS),
                                     ('delay_compensation', self._delay_comp,
                                      DELAY_COMPENSATIONS),
                                     ('predictor', pred_kind, PREDICTORS),
                                     ('fault_estimate_source', self._fault_source,
                                      FAULT_SOURCES)):
            if value not in allowed:
                raise ValueError(f'{name} must be one of {allowed}, got {value!r}')
        gains = {g: declare(self, f'{kind}.{g}', default, f'{g} of {kind} (diagonal)',
                            read_only=True) for g, default in GAINS[kind].items()}
        try:
            arm = TwoLinkArm()
            self.N = np.reshape(N, (2, -1))
            self.law = make_law(kind, arm, self.N, {k: list(v) for k, v in gains.items()}, ff,
                                comp)
            traj = SinusoidalTrajectory(tuple(amplitude), tuple(omega))
            # an oracle knows f as it happens; the observer's estimate is td old on arrival
            self.predictor = make_predictor(
                pred_kind, arm, self.N, h=pred_step, horizon=max_horizon,
                fault_history='latest' if self._fault_source == 'observer' else 'recorded')
            self.loop = DelayCompensatedLaw(self.law, self.predictor, traj, self._latency,
                                            self._delay_comp == 'predictor')
        except (ModelError, ValueError) as exc:
            raise ValueError(f'invalid controller parameter: {exc}') from exc

        self.latest = None
        self._last_rx = None
        self._last_stamp = -math.inf
        self.f_hat = np.zeros(self.N.shape[1])
        self._f_stamp_ns = -1
        self._rate = (FaultRateEstimator(self.N.shape[1], rate_window, rate_limit)
                      if self._fault_source == 'observer' and self._extrapolate else None)
        self._period_ns = seconds_to_ns(1.0 / rate)
        self._pending_tick_ns = None
        self._pending_since = 0.0
        self.diverged_at = None
        self.counters = {'samples': 0, 'samples_dropped': 0, 'ticks': 0, 'commands': 0,
                         'stale_ticks': 0, 'horizon_rejected': 0, 'lockstep_stalls': 0,
                         'estimates_dropped': 0, 'last_drop_reason': ''}
        self._tick_cost = []
        self._horizon = float('nan')
        self._input_topic = declare(self, 'input_topic', '/joint_states_delayed',
                                    'delayed joint states', read_only=True)
        self._input_peers = declare(
            self, 'lockstep_input_subscribers', 1, 'lockstep: subscribers of input_topic in '
            'the graph (this node, the observer, a recorder) before answering the plant',
            read_only=True, min_value=1, max_value=100)
        self._inputs = [self.create_subscription(JointState, self._input_topic,
                                                 self._on_sample, STATE_QOS)]
        if self._fault_source != 'zero':
            topic = ('/plant/true_fault' if self._fault_source == 'oracle'
                     else '/fault_observer/fault_estimate')
            self._inputs.append(self.create_subscription(JointState, topic,
                                                         self._on_fault_torque, STATE_QOS))
        self._pub = self.create_publisher(Float64MultiArray, '/ftc_controller/commands', STATE_QOS)
        self._pub_stamped = None
        if self._lockstep:
            self._wall = Clock(clock_type=ClockType.STEADY_TIME)
            if not self.get_parameter('use_sim_time').value:
                raise ValueError('lockstep needs use_sim_time: true (the plant drives /clock)')
            self.create_subscription(ClockMsg, '/clock', self._on_clock, STATE_QOS)
            self._stall_timer = self.create_timer(0.1, self._check_stall, clock=self._wall)
            # The plant starts once it sees our stamped-command publisher: create it only when
            # our inputs are connected, so that no early sample is missed.
            self._ready_timer = self.create_timer(0.05, self._check_inputs, clock=self._wall)
        else:
            self._open_stamped()
            self._timer = self.create_timer(1.0 / rate, self._on_tick)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, period)
        self.get_logger().info(
            f'{kind} ({ff}), delay compensation {self._delay_comp}, {rate:g} Hz, f_hat '
            f"{'ORACLE (true fault)' if self._fault_source == 'oracle' else self._fault_source}")

    def _on_sample(self, msg: JointState) -> None:
        parsed = parse_joint_state(msg, self._names)
        if isinstance(parsed, str) or parsed[0] < self._last_stamp:
            reason = parsed if isinstance(parsed, str) else 'stamp went backwards'
            self.counters['samples_dropped'] += 1
            self.counters['last_drop_reason'] = reason
            self.get_logger().warn(f'dropped sample: {reason}', throttle_duration_sec=1.0)
            return
        if self._origin < 0.0:
            self._origin = parsed[0]
        self._last_stamp = parsed[0]
        self.latest = parsed
        self._last_rx = self.get_clock().now().nanoseconds * 1e-9
        self.counters['samples'] += 1
        if self._lockstep:
            self._try_lockstep_tick()

    def _on_fault_torque(self, msg: JointState) -> None:
        """f_hat from a JointState whose effort is N f per joint (truth or estimate)."""
        if len(msg.effort) != 2 or not all(math.isfinite(v) for v in msg.effort):
            self.counters['estimates_dropped'] += 1
            return
        self.f_hat = np.linalg.lstsq(self.N, np.asarray(msg.effort), rcond=None)[0]
        self._f_stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._rate is not None:
            self._rate.update(self._f_stamp_ns * 1e-9, self.f_hat)
        if self._lockstep:
            self._try_lockstep_tick()

    # -- lockstep -----------------------------------------------------------------------
    def _open_stamped(self) -> None:
        self._pub_stamped = self.create_publisher(JointState, '/ftc_controller/command_stamped',
                                                  STATE_QOS)

    def _check_inputs(self) -> None:
        if (all(sub.get_publisher_count() >= 1 for sub in self._inputs)
                and self.count_subscribers(self._input_topic) >= self._input_peers):
            self._ready_timer.cancel()
            self._open_stamped()
            self.get_logger().info('lockstep: inputs connected; answering the plant')

    def _on_clock(self, msg: ClockMsg) -> None:
        t_ns = stamp_to_ns(msg.clock)
        if self._pending_tick_ns is not None:
            # the plant moved on without our answer (it does not wait before its start-up)
            self._lockstep_tick(self._pending_tick_ns)
        self._pending_tick_ns = t_ns
        self._pending_since = time.monotonic()
        self._try_lockstep_tick()

    def _inputs_ready(self, t_ns: int) -> bool:
        if self._fault_source == 'oracle' and self._f_stamp_ns < t_ns:
            return False  # the plant publishes its true fault with the sample at t
        due_ns = t_ns - self._lockstep_delay_ns
        if due_ns < 0:
            return True  # nothing can have been released yet
        due_ns -= due_ns % self._period_ns
        if self._last_stamp * 1e9 < due_ns - 0.5:
            return False
        return self._fault_source != 'observer' or self._f_stamp_ns >= due_ns

    def _try_lockstep_tick(self) -> None:
        if self._pending_tick_ns is not None and self._inputs_ready(self._pending_tick_ns):
            self._lockstep_tick(self._pending_tick_ns)

    def _check_stall(self) -> None:
        if (self._pending_tick_ns is not None
                and time.monotonic() - self._pending_since > self._lockstep_timeout):
            self.counters['lockstep_stalls'] += 1
            self.get_logger().error(
                f'lockstep: inputs for t = {self._pending_tick_ns * 1e-9:.3f} s did not arrive '
                f'within {self._lockstep_timeout:g} s (newest sample {self._last_stamp:.3f} s, '
                f'estimate {self._f_stamp_ns * 1e-9:.3f} s); ticking without them (this run is '
                'no longer deterministic)')
            self._lockstep_tick(self._pending_tick_ns)

    def _lockstep_tick(self, t_ns: int) -> None:
        self._pending_tick_ns = None
        u = self._compute(t_ns * 1e-9, t_ns * 1e-9)
        self._publish_stamped(t_ns, u)

    # -- ticks --------------------------------------------------------------------------
    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        now = now_ns * 1e-9
        u = self._compute(now, self._last_rx)
        self._publish_stamped(now_ns, u)

    def _publish_stamped(self, t_ns: int, u) -> None:
        if self._pub_stamped is None:
            return
        msg = JointState(name=self._names)
        msg.header.stamp = ns_to_stamp(t_ns)
        if u is not None:
            msg.effort = [float(u[0]), float(u[1])]
        self._pub_stamped.publish(msg)

    def _compute(self, now: float, last_rx: float | None):
        """The command for a tick at ROS time `now` [s], published on /ftc_controller/commands,
        or None (stale, horizon, diverged)."""
        self.counters['ticks'] += 1
        if self.diverged_at is not None:
            return None
        if self.latest is None or now - last_rx > self._stale:
            self.counters['stale_ticks'] += 1
            return None
        c0 = time.perf_counter()
        t = now - max(self._origin, 0.0)
        t_s, x_s, u_s = self.latest
        t_s -= max(self._origin, 0.0)
        if self._divergence > 0.0:
            error = np.max(np.abs(self.loop.trajectory.sample(t_s)[0] - x_s[:2]))
            if not error <= self._divergence:
                self.diverged_at = t_s
                self.get_logger().error(
                    f'diverged: tracking error {error:.3g} rad at t = {t_s:.3f} s exceeds '
                    f'{self._divergence:g} rad; no more commands')
                return None
        try:
            tick = self.loop.command(t, t_s, x_s, u_s, self.f_hat,
                                     None if self._rate is None else self._rate.rate)
        except HorizonError as exc:
            self.counters['horizon_rejected'] += 1
            self.get_logger().warn(f'no command: {exc}', throttle_duration_sec=1.0)
            return None
        self._horizon = tick.horizon
        u = tick.u
        self._pub.publish(Float64MultiArray(data=[float(u[0]), float(u[1])]))
        self.counters['commands'] += 1
        self._tick_cost.append(time.perf_counter() - c0)
        return u

    def _diagnostics(self):
        c = self.counters
        cost = np.array(self._tick_cost[-2000:]) * 1e3
        self._tick_cost = self._tick_cost[-2000:]
        stale = self.latest is None or (
            self.get_clock().now().nanoseconds * 1e-9 - self._last_rx > self._stale)
        level = ERROR if self.diverged_at is not None or c['lockstep_stalls'] else (
            WARN if stale or c['samples_dropped'] else OK)
        message = (f'diverged at t = {self.diverged_at:.3f} s: no commands'
                   if self.diverged_at is not None else
                   f"lockstep stalled {c['lockstep_stalls']} times" if c['lockstep_stalls'] else
                   'no delayed sample: publishing nothing (plant timeout policy holds the arm)'
                   if stale else 'dropping bad samples' if c['samples_dropped'] else 'running')
        yield status('ftc_controller', level, message, {
            **c, 'fault_estimate_source': self._fault_source,
            'delay_compensation': self._delay_comp, 'horizon_s': self._horizon,
            'tick_cost_ms_mean': float(cost.mean()) if cost.size else float('nan'),
            'tick_cost_ms_max': float(cost.max()) if cost.size else float('nan'),
            'predictor_reanchors': getattr(self.predictor, 'reanchors', 0),
            'lockstep': self._lockstep, 'diverged_at': self.diverged_at,
            'fault_rate': None if self._rate is None else self._rate.rate.tolist(),
        }, hardware_id='ftc_controller')


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
