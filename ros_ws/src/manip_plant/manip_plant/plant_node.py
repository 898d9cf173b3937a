"""plant_node: the simulated two-link arm with an actuator fault, as a ROS 2 node.

Subscribes /ftc_controller/commands (std_msgs/Float64MultiArray, 2 torques [N m], held);
publishes /joint_states, the true fault and disturbance torques for analysis, /diagnostics, and
/clock when it is the sim-time source. All the physics is in manip_plant.plant.
"""
from __future__ import annotations

import math
import time

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.params import declare
from ftc_common.qos import STATE_QOS
from ftc_common.spin import run_node
from ftc_common.stamps import ns_to_stamp, seconds_to_ns, stamp_to_ns
from manip_model import ModelError, TwoLinkArm

from .faults import CASE3_FORMS, BoundedDisturbance, ZeroDisturbance, fault_case
from .plant import TIMEOUT_POLICIES, PlantSimulator

# Reliable and deep enough to hold a 0.1 s stall at 1 kHz: a recorder must see every sample.
RUNTIME_PARAMS = ('effort_limit', 'command_timeout', 'timeout_policy', 'timeout_damping',
                  'real_time_factor')


class PlantNode(Node):
    """Fixed-step RK4 plant. Plant time t = k / physics_rate from the start of the node; a sample
    published with stamp S is the state at t = S - start_stamp.

    Wall-clock mode: stepping follows the node's ROS clock and catches up after a stall.
    Sim-time mode (`sim_time: true`): the plant is the clock source, publishes /clock = t and
    runs at `real_time_factor` times wall speed (0: as fast as it can).
    Lockstep (`lockstep: true`, sim time): at each joint_states sample the plant publishes
    /clock and the sample, then waits for the controller's /ftc_controller/command_stamped
    answer for that time; the command acts from the next physics step (the reference
    simulation's timing). Nothing then depends on how fast the machine is. It starts once
    `lockstep_peers` nodes follow its /clock and a command publisher is matched, plus
    `lockstep_settle` seconds for the rest of the graph to connect.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__('plant', **kwargs)
        p = self._declare_parameters()
        if p['sim_time'] and self.get_parameter('use_sim_time').value:
            raise ValueError('sim_time: true makes the plant the clock source; it cannot also '
                             'have use_sim_time: true')
        decimation = p['physics_rate'] / p['publish_rate']
        if abs(decimation - round(decimation)) > 1e-9 or round(decimation) < 1:
            raise ValueError(f"publish_rate {p['publish_rate']} must divide physics_rate "
                             f"{p['physics_rate']}")
        self._decimation = int(round(decimation))
        truth_decimation = p['physics_rate'] / p['truth_rate']
        if abs(truth_decimation - round(truth_decimation)) > 1e-9 or round(truth_decimation) < 1:
            raise ValueError(f"truth_rate {p['truth_rate']} must divide physics_rate "
                             f"{p['physics_rate']}")
        self._truth_decimation = int(round(truth_decimation))
        try:
            arm = TwoLinkArm(l1=p['l1'], l2=p['l2'], m1=p['m1'], m2=p['m2'], g=p['gravity'])
            fault = fault_case(p['fault_case'], p['fault_case3_form'], p['fault_scale'],
                               p['fault_time_shift'])
            n_cols = len(p['fault_distribution']) // 2
            if len(p['fault_distribution']) != 2 * fault.dim or n_cols < 1:
                raise ModelError(f'fault_distribution must have {2 * fault.dim} values (2 x p, '
                                 'row-major)')
            disturbance = (BoundedDisturbance(p['disturbance_bound'], seed=p['disturbance_seed'])
                           if p['disturbance_bound'] > 0.0 else ZeroDisturbance())
            self.sim = PlantSimulator(
                arm=arm, fault=fault, disturbance=disturbance,
                N=np.reshape(p['fault_distribution'], (2, -1)), D=np.eye(2),
                physics_rate=p['physics_rate'],
                x0=np.concatenate([p['initial_position'], p['initial_velocity']]),
                effort_limit=p['effort_limit'], command_timeout=p['command_timeout'],
                timeout_policy=p['timeout_policy'], timeout_damping=p['timeout_damping'])
        except ModelError as exc:
            raise ValueError(f'invalid plant parameter: {exc}') from exc
        self._names = list(p['joint_names'])
        if len(self._names) != 2:
            raise ValueError('joint_names must name 2 joints')
        self._sim_time = p['sim_time']
        self._rtf = p['real_time_factor']
        self._duration = p['duration']
        self._max_steps = max(1, int(p['physics_rate'] * 0.05))  # 50 ms of physics per callback
        self._lockstep = p['lockstep']
        self._velocity_limit = p['safety_velocity_limit']
        self._progress_period = p['progress_period']
        self._next_progress = p['progress_period']
        self._wall_start = time.monotonic()
        self.stopped_reason = ''
        if self._lockstep and not (self._sim_time and self._rtf == 0.0):
            raise ValueError('lockstep needs sim_time: true and real_time_factor: 0.0')
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._pub_state = self.create_publisher(JointState, 'joint_states', STATE_QOS)
        self._pub_fault = self.create_publisher(JointState, '~/true_fault', STATE_QOS)
        self._pub_dist = (self.create_publisher(JointState, '~/true_disturbance', STATE_QOS)
                          if p['disturbance_bound'] > 0.0 else None)
        # Reused messages: rclpy serialises at publish(), so this is safe and saves allocations.
        self._state_msg = JointState(name=self._names)
        self._truth_msg = JointState(name=self._names)
        self._pub_clock = (self.create_publisher(ClockMsg, '/clock', 10) if self._sim_time
                           else None)
        if self._lockstep:
            self._sub_command = self.create_subscription(
                JointState, '/ftc_controller/command_stamped', self._on_stamped_command,
                STATE_QOS)
        else:
            self.create_subscription(Float64MultiArray, '/ftc_controller/commands',
                                     self._on_command, 10)
        self._awaiting_ns = None
        self.lockstep_counters = {'rounds': 0, 'unexpected_commands': 0}
        # done at `duration` or at a safety stop; run_node then returns
        self.finished = Future()

        # The pacing clock: ROS time in wall mode, the steady clock when we are the time source.
        self._pace_clock = Clock(clock_type=ClockType.STEADY_TIME) if self._sim_time \
            else self.get_clock()
        self._pace_start_ns = self._pace_clock.now().nanoseconds
        self._pace_base_steps = 0
        # Stamp origin: sample time 0 of the plant. 0 in sim time (the /clock we publish).
        self.start_stamp_ns = 0 if self._sim_time else self.get_clock().now().nanoseconds
        self.max_lag_steps = 0
        period = 1.0 / p['physics_rate'] if self._rtf > 0.0 or not self._sim_time else 0.0
        if self._sim_time and self._rtf > 0.0:
            period /= self._rtf
        if self._lockstep:
            self._lockstep_peers = p['lockstep_peers']
            self._lockstep_settle = p['lockstep_settle']
            self._lockstep_state_subs = p['lockstep_state_subscribers']
            self._ready_since = None
            self._timer = self.create_timer(0.05, self._lockstep_startup,
                                            clock=self._pace_clock)
        else:
            self._timer = self.create_timer(period, self._on_timer, clock=self._pace_clock)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'])
        self.get_logger().info(
            f"plant: {p['physics_rate']:g} Hz physics, {p['publish_rate']:g} Hz joint_states, "
            f"fault case {p['fault_case']}"
            + (f" ({p['fault_case3_form']})" if p['fault_case'] == 3 else '')
            + (', sim time, lockstep' if self._lockstep else
               f", sim time x{self._rtf:g}" if self._sim_time else ', wall clock')
            + (f", stops at t = {self._duration:g} s" if self._duration > 0 else ''))

    # -- parameters ---------------------------------------------------------------------------
    def _declare_parameters(self) -> dict:
        big = 1e9
        d = {}
        d['physics_rate'] = declare(self, 'physics_rate', 1000.0, 'RK4 step rate [Hz]',
                                    read_only=True, min_value=1.0, max_value=1e6)
        d['publish_rate'] = declare(self, 'publish_rate', 1000.0,
                                    'joint_states rate [Hz]; must divide physics_rate',
                                    read_only=True, min_value=1.0, max_value=1e6)
        d['truth_rate'] = declare(self, 'truth_rate', 100.0,
                                  'rate of ~/true_fault and ~/true_disturbance [Hz]; must '
                                  'divide physics_rate', read_only=True, min_value=1.0,
                                  max_value=1e6)
        d['initial_position'] = declare(self, 'initial_position', [0.0, 0.0],
                                        'q(0) [rad], from the horizontal', read_only=True)
        d['initial_velocity'] = declare(self, 'initial_velocity', [0.0, 0.0], 'qd(0) [rad/s]',
                                        read_only=True)
        for name, default, what in (('l1', 1.0, 'link 1 length [m]'),
                                    ('l2', 0.8, 'link 2 length [m]'),
                                    ('m1', 1.0, 'mass at the end of link 1 [kg]'),
                                    ('m2', 1.0, 'mass at the end of link 2 [kg]')):
            d[name] = declare(self, name, default, what, read_only=True, min_value=1e-6,
                              max_value=big)
        d['gravity'] = declare(self, 'gravity', 9.81, 'gravitational acceleration [m/s^2]',
                               read_only=True, min_value=0.0, max_value=big)
        d['fault_case'] = declare(self, 'fault_case', 0,
                                  '0 none, 1 constant, 2 slow sine, 3 fast ramp (section 5.1)',
                                  read_only=True, min_value=0, max_value=3)
        d['fault_case3_form'] = declare(
            self, 'fault_case3_form', 'printed',
            "case 3 on [50, 80]: 'printed' 24 - 0.7(t-20) or 'triangle' 42 - 0.7(t-20)",
            read_only=True, additional_constraints=f'one of {CASE3_FORMS}')
        d['fault_scale'] = declare(self, 'fault_scale', 1.0, 'multiplies the fault magnitude',
                                   read_only=True, min_value=-big, max_value=big)
        d['fault_time_shift'] = declare(self, 'fault_time_shift', 0.0,
                                        'moves fault onset and end [s]', read_only=True,
                                        min_value=-big, max_value=big)
        d['fault_distribution'] = declare(self, 'fault_distribution', [1.0, 1.0],
                                          'N, 2 x p row-major (p = 1: [N1, N2])', read_only=True)
        d['disturbance_bound'] = declare(self, 'disturbance_bound', 0.0,
                                         'bound of ||d(t)|| [N m]; 0 = no disturbance',
                                         read_only=True, min_value=0.0, max_value=big)
        d['disturbance_seed'] = declare(self, 'disturbance_seed', 0,
                                        'seed of the disturbance phases', read_only=True,
                                        min_value=0, max_value=2**31 - 1)
        d['effort_limit'] = declare(self, 'effort_limit', 300.0, 'torque saturation [N m]',
                                    min_value=1e-6, max_value=big)
        d['command_timeout'] = declare(self, 'command_timeout', 0.1,
                                       'no command for this long [s] -> timeout policy',
                                       min_value=1e-6, max_value=big)
        d['timeout_policy'] = declare(self, 'timeout_policy', 'gravity_damping',
                                      'what to apply without commands',
                                      additional_constraints=f'one of {TIMEOUT_POLICIES}')
        d['timeout_damping'] = declare(self, 'timeout_damping', 5.0,
                                       'joint damping of the timeout policy [N m s/rad]',
                                       min_value=0.0, max_value=big)
        d['sim_time'] = declare(self, 'sim_time', False,
                                'be the clock source: publish /clock, pace by real_time_factor',
                                read_only=True)
        d['real_time_factor'] = declare(self, 'real_time_factor', 1.0,
                                        'sim-time speed; 0 = as fast as possible',
                                        min_value=0.0, max_value=1e4)
        d['duration'] = declare(self, 'duration', 0.0,
                                'stop after this much plant time [s]; 0 = run until shut down',
                                read_only=True, min_value=0.0, max_value=big)
        d['lockstep'] = declare(self, 'lockstep', False,
                                'sim time: wait at each sample for the controller\'s stamped '
                                'command (deterministic runs)', read_only=True)
        d['lockstep_peers'] = declare(self, 'lockstep_peers', 1,
                                      'lockstep: matched /clock subscriptions before the start',
                                      read_only=True, min_value=0, max_value=100)
        d['lockstep_state_subscribers'] = declare(
            self, 'lockstep_state_subscribers', 1, 'lockstep: matched joint_states subscribers '
            '(relay, recorder) before the start', read_only=True, min_value=0, max_value=100)
        d['lockstep_settle'] = declare(self, 'lockstep_settle', 1.0,
                                       'lockstep: wall time between the peers being matched '
                                       'and the first sample [s]', read_only=True,
                                       min_value=0.0, max_value=600.0)
        d['safety_velocity_limit'] = declare(
            self, 'safety_velocity_limit', 0.0, 'stop the run when a joint speed exceeds this '
            '[rad/s] (a diverging loop); 0 = never', read_only=True, min_value=0.0,
            max_value=big)
        d['progress_period'] = declare(self, 'progress_period', 0.0,
                                       'log the plant time every this much of it [s]; 0 = '
                                       'never', read_only=True, min_value=0.0, max_value=big)
        d['joint_names'] = declare(self, 'joint_names', ['joint1', 'joint2'],
                                   'names in joint_states', read_only=True)
        d['diagnostics_period'] = declare(self, 'diagnostics_period', 1.0,
                                          '/diagnostics period [s]', read_only=True,
                                          min_value=0.01, max_value=3600.0)
        for key in ('initial_position', 'initial_velocity'):
            v = d[key]
            if len(v) != 2 or not all(math.isfinite(x) for x in v):
                raise ValueError(f'{key} must be 2 finite numbers, got {list(v)}')
        if not all(math.isfinite(x) for x in d['fault_distribution']):
            raise ValueError('fault_distribution must be finite')
        if d['fault_case3_form'] not in CASE3_FORMS:
            raise ValueError(f"fault_case3_form must be one of {CASE3_FORMS}, got "
                             f"{d['fault_case3_form']!r}")
        if d['timeout_policy'] not in TIMEOUT_POLICIES:
            raise ValueError(f"timeout_policy must be one of {TIMEOUT_POLICIES}")
        return d

    def _validate_parameters(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name == 'timeout_policy' and prm.value not in TIMEOUT_POLICIES:
                return SetParametersResult(
                    successful=False, reason=f'timeout_policy must be one of {TIMEOUT_POLICIES}')
            if prm.name == 'real_time_factor' and not self._sim_time:
                return SetParametersResult(successful=False,
                                           reason='real_time_factor applies in sim_time mode only')
            if prm.name == 'real_time_factor' and (prm.value == 0.0) != (self._rtf == 0.0):
                return SetParametersResult(
                    successful=False, reason='cannot switch between paced and as-fast-as-possible'
                    ' at run time')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        for prm in params:
            if prm.name == 'real_time_factor':
                self._rebase_pacing(prm.value)
            elif prm.name in RUNTIME_PARAMS:
                setattr(self.sim, prm.name, prm.value)

    def _rebase_pacing(self, rtf: float) -> None:
        self._pace_start_ns = self._pace_clock.now().nanoseconds
        self._pace_base_steps = self.sim.counters.steps
        self._rtf = rtf
        self._timer.timer_period_ns = int(1e9 * self.sim.h / rtf)

    # -- callbacks ------------------------------------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        self._set_command(msg.data, '/ftc_controller/commands')

    def _set_command(self, torques, topic: str) -> None:
        reason = self.sim.set_command(torques)
        if reason is not None:
            self.get_logger().warn(f'dropped command on {topic}: {reason} '
                                   f'({self.sim.counters.commands_rejected} so far)',
                                   throttle_duration_sec=1.0)

    def _steps_due(self) -> int:
        """How many physics steps the pacing clock says should have been taken by now."""
        if self._sim_time and self._rtf == 0.0:
            return self.sim.counters.steps + self._decimation
        elapsed = (self._pace_clock.now().nanoseconds - self._pace_start_ns) * 1e-9
        speed = self._rtf if self._sim_time else 1.0
        # +1: the step starting at the sample time t_k may be taken as soon as t_k is reached.
        return self._pace_base_steps + int(math.floor(elapsed * speed / self.sim.h + 1e-9)) + 1

    def _on_timer(self) -> None:
        if self.finished.done():
            return
        due = self._steps_due()
        lag = due - self.sim.counters.steps
        self.max_lag_steps = max(self.max_lag_steps, lag - 1)
        for _ in range(min(lag, self._max_steps)):
            self._step_once()
            if self.finished.done():
                return

    def _step_once(self) -> None:
        self._publish_step()
        self.sim.step()
        self._after_step()

    def _publish_step(self) -> None:
        """What is due at the current step, before it is taken: /clock and the sample (state,
        and the torque held over the step), the truth topics."""
        sim = self.sim
        k, t = sim.counters.steps, sim.t
        stamp = None
        if k % self._decimation == 0:
            stamp = ns_to_stamp(self.start_stamp_ns + seconds_to_ns(t))
            if self._pub_clock is not None:
                self._pub_clock.publish(ClockMsg(clock=stamp))
            self._publish_state(stamp, sim.x, sim.held_torque())
        if k % self._truth_decimation == 0:
            if stamp is None:
                stamp = ns_to_stamp(self.start_stamp_ns + seconds_to_ns(t))
            self._publish_truth(self._pub_fault, stamp, sim.fault_torque(t))
            if self._pub_dist is not None:
                self._publish_truth(self._pub_dist, stamp, sim.disturbance_torque(t))

    def _after_step(self) -> None:
        sim = self.sim
        if self._velocity_limit > 0.0 and not np.all(np.abs(sim.x[2:]) <= self._velocity_limit):
            self.stopped_reason = (f'safety stop: joint speed {np.round(sim.x[2:], 1).tolist()}'
                                   f' rad/s beyond {self._velocity_limit:g} at t = {sim.t:.3f} s')
            self.get_logger().error(self.stopped_reason)
            self._finish()
        elif self._duration > 0.0 and sim.t >= self._duration - 0.5 * sim.h:
            self._finish()
        elif self._progress_period > 0.0 and sim.t >= self._next_progress - 0.5 * sim.h:
            self._next_progress += self._progress_period
            wall = time.monotonic() - self._wall_start
            self.get_logger().info(f'plant time {sim.t:.3f} s, {wall:.1f} s wall')

    # -- lockstep -------------------------------------------------------------------------
    def _lockstep_startup(self) -> None:
        ready = (self._pub_clock.get_subscription_count() >= self._lockstep_peers
                 and self._pub_state.get_subscription_count() >= self._lockstep_state_subs
                 and self._sub_command.get_publisher_count() >= 1)
        now = time.monotonic()
        if not ready:
            self._ready_since = None
            return
        if self._ready_since is None:
            self._ready_since = now
            self.get_logger().info(f'lockstep: peers matched; starting in '
                                   f'{self._lockstep_settle:g} s')
        if now - self._ready_since >= self._lockstep_settle:
            self._timer.cancel()
            self._lockstep_publish()

    def _lockstep_publish(self) -> None:
        self._publish_step()
        self._awaiting_ns = self.start_stamp_ns + seconds_to_ns(self.sim.t)

    def _on_stamped_command(self, msg: JointState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._awaiting_ns is None or stamp_ns != self._awaiting_ns:
            self.lockstep_counters['unexpected_commands'] += 1
            self.get_logger().warn(f'lockstep: command for t = {stamp_ns * 1e-9:.3f} s not '
                                   'awaited; ignored', throttle_duration_sec=1.0)
            return
        self._awaiting_ns = None
        self.lockstep_counters['rounds'] += 1
        sim = self.sim
        for i in range(self._decimation):
            if i > 0:
                self._publish_step()
            sim.step()
            if i == 0 and len(msg.effort):
                # as in the reference simulation: the answer acts from the next physics step
                self._set_command(msg.effort, '/ftc_controller/command_stamped')
            self._after_step()
            if self.finished.done():
                return
        self._lockstep_publish()

    def _publish_state(self, stamp, x: np.ndarray, applied: np.ndarray) -> None:
        msg = self._state_msg
        msg.header.stamp = stamp
        msg.position = [float(x[0]), float(x[1])]
        msg.velocity = [float(x[2]), float(x[3])]
        msg.effort = [float(applied[0]), float(applied[1])]
        self._pub_state.publish(msg)

    def _publish_truth(self, pub, stamp, value: np.ndarray) -> None:
        msg = self._truth_msg
        msg.header.stamp = stamp
        msg.effort = [float(v) for v in value]
        pub.publish(msg)

    def _finish(self) -> None:
        if self.finished.done():
            return
        self._diag.publish()
        c = self.sim.counters
        self.get_logger().info(
            f'plant finished at t = {self.sim.t:.3f} s: q = {np.round(self.sim.x[:2], 4).tolist()}'
            f' rad, energy {self.sim.arm.energy(self.sim.x[:2], self.sim.x[2:]):.3f} J; '
            f'{c.commands_accepted} commands, {c.commands_rejected} rejected, '
            f'{c.saturated_steps} saturated steps, {c.timeout_steps} timeout steps, '
            f'worst lag {self.max_lag_steps} steps')
        self.finished.set_result(True)

    def _diagnostics(self):
        c = self.sim.counters
        if c.commands_rejected or self.sim.in_timeout:
            level, message = WARN, ('command timeout: ' + self.sim.timeout_policy
                                    if self.sim.in_timeout else
                                    f'rejected commands: {c.last_reject_reason}')
        else:
            level, message = OK, 'running'
        yield status('manip_plant: physics', level, message, {
            'plant_time': self.sim.t, 'steps': c.steps,
            'commands_accepted': c.commands_accepted, 'commands_rejected': c.commands_rejected,
            'last_reject_reason': c.last_reject_reason, 'saturated_steps': c.saturated_steps,
            'timeout_steps': c.timeout_steps, 'in_timeout': self.sim.in_timeout,
            'max_lag_steps': self.max_lag_steps, 'start_stamp_ns': self.start_stamp_ns,
            'lockstep': self._lockstep, **self.lockstep_counters,
            'stopped_reason': self.stopped_reason,
        }, hardware_id='manip_plant')


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
