"""controller_node: the fault-tolerant controller on the delayed joint states.

Subscribes the delayed JointState (`input_topic`) and, for oracle experiments, the plant's true
fault; publishes /ftc_controller/commands (std_msgs/Float64MultiArray, 2 torques [N m]) at
`control_rate`. The laws and the predictor are in ftc_controller.laws / .predictor.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.params import declare
from ftc_common.spin import run_node
from ftc_common.joint_state import parse_joint_state
from manip_model import ModelError, SinusoidalTrajectory, TwoLinkArm

from .laws import CONTROLLERS, FEEDFORWARDS, make_law
from .loop import DelayCompensatedLaw
from .predictor import PREDICTORS, HorizonError, make_predictor

STATE_QOS = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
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
                pred_kind, arm, self.N, h=1.0 / rate, horizon=max_horizon,
                fault_history='latest' if self._fault_source == 'observer' else 'recorded')
            self.loop = DelayCompensatedLaw(self.law, self.predictor, traj, self._latency,
                                            self._delay_comp == 'predictor')
        except (ModelError, ValueError) as exc:
            raise ValueError(f'invalid controller parameter: {exc}') from exc

        self.latest = None
        self._last_rx = None
        self._last_stamp = -math.inf
        self.f_hat = np.zeros(self.N.shape[1])
        self.counters = {'samples': 0, 'samples_dropped': 0, 'ticks': 0, 'commands': 0,
                         'stale_ticks': 0, 'horizon_rejected': 0, 'last_drop_reason': ''}
        self._tick_cost = []
        self._horizon = float('nan')
        self.create_subscription(JointState, declare(
            self, 'input_topic', '/joint_states_delayed', 'delayed joint states',
            read_only=True), self._on_sample, STATE_QOS)
        if self._fault_source != 'zero':
            topic = ('/plant/true_fault' if self._fault_source == 'oracle'
                     else '/fault_observer/fault_estimate')
            self.create_subscription(JointState, topic, self._on_fault_torque, STATE_QOS)
        self._pub = self.create_publisher(Float64MultiArray, '/ftc_controller/commands', 10)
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

    def _on_fault_torque(self, msg: JointState) -> None:
        """f_hat from a JointState whose effort is N f per joint (truth or estimate)."""
        if len(msg.effort) == 2 and all(math.isfinite(v) for v in msg.effort):
            self.f_hat = np.linalg.lstsq(self.N, np.asarray(msg.effort), rcond=None)[0]

    def _on_tick(self) -> None:
        self.counters['ticks'] += 1
        now = self.get_clock().now().nanoseconds * 1e-9
        if self.latest is None or now - self._last_rx > self._stale:
            self.counters['stale_ticks'] += 1
            return
        c0 = time.perf_counter()
        t = now - max(self._origin, 0.0)
        t_s, x_s, u_s = self.latest
        t_s -= max(self._origin, 0.0)
        try:
            tick = self.loop.command(t, t_s, x_s, u_s, self.f_hat)
        except HorizonError as exc:
            self.counters['horizon_rejected'] += 1
            self.get_logger().warn(f'no command: {exc}', throttle_duration_sec=1.0)
            return
        self._horizon = tick.horizon
        u = tick.u
        self._pub.publish(Float64MultiArray(data=[float(u[0]), float(u[1])]))
        self.counters['commands'] += 1
        self._tick_cost.append(time.perf_counter() - c0)

    def _diagnostics(self):
        c = self.counters
        cost = np.array(self._tick_cost[-2000:]) * 1e3
        self._tick_cost = self._tick_cost[-2000:]
        stale = self.latest is None or (
            self.get_clock().now().nanoseconds * 1e-9 - self._last_rx > self._stale)
        level = WARN if stale or c['samples_dropped'] else OK
        message = ('no delayed sample: publishing nothing (plant timeout policy holds the arm)'
                   if stale else 'dropping bad samples' if c['samples_dropped'] else 'running')
        yield status('ftc_controller', level, message, {
            **c, 'fault_estimate_source': self._fault_source,
            'delay_compensation': self._delay_comp, 'horizon_s': self._horizon,
            'tick_cost_ms_mean': float(cost.mean()) if cost.size else float('nan'),
            'tick_cost_ms_max': float(cost.max()) if cost.size else float('nan'),
            'predictor_reanchors': getattr(self.predictor, 'reanchors', 0),
        }, hardware_id='ftc_controller')


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
