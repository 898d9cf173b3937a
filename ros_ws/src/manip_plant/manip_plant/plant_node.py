"""plant_node: the simulated two-link arm with an actuator fault, as a ROS 2 node.

Subscribes /ftc_controller/commands (std_msgs/Float64MultiArray, 2 torques [N m], held), or in
lockstep and with `timed_commands` /ftc_controller/command_stamped (each applied at the instant
its controller predicted from its stamp); publishes /joint_states, the true fault and
disturbance torques for analysis, /diagnostics, and /clock when it is the sim-time source.

Clock modes (manip_plant.clock_modes): wall clock, sim time at `real_time_factor` x wall
speed (0 = as fast as it can) with the plant as the clock source, lockstep (the owner of
ftc_common.lockstep). Behaviour is in manip_plant.runtime, the physics in manip_plant.plant,
parameters in manip_plant.params.
"""
from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray

from ftc_common import cdr, lockstep
from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.params import declare_spec
from ftc_common.liveliness import PeerWatch
from ftc_common.qos import COMMAND_QOS, OUTPUT_QOS
from ftc_common.spin import run_node
from ftc_common.stamps import ns_to_stamp, seconds_to_ns, stamp_to_ns
from ftc_common.throttle import Throttled

from .clock_modes import ClockMode
from .params import SPEC
from .runtime import PlantRuntime
from .status_file import StatusFile


class PlantNode(Node):
    """Plant time t = k / physics_rate from the start of the node; a sample stamped S is the
    state at t = S - start_stamp (sim time: start_stamp = 0)."""

    def __init__(self, **kwargs) -> None:
        super().__init__('plant', **kwargs)
        p = declare_spec(self, SPEC, self._apply)
        if p['sim_time'] and self.get_parameter('use_sim_time').value:
            raise ValueError('sim_time: true makes the plant the clock source; it cannot also '
                             'have use_sim_time: true')
        self.runtime = rt = PlantRuntime(p)
        self.sim = rt.sim
        self._warn_rejected = Throttled(self.get_logger().warn)
        self._warn_unexpected = Throttled(self.get_logger().warn)
        self.mode = ClockMode(p['sim_time'], p['real_time_factor'], p['lockstep'],
                              p['physics_rate'])
        self._sim_time, self._lockstep = p['sim_time'], p['lockstep']
        # written by a thread of its own: file I/O on a busy disk once froze the physics
        self._status_file = StatusFile(p['run_status_file']) if p['run_status_file'] else None
        self._progress_period = self._next_progress = p['progress_period']
        self._max_steps = max(1, int(p['physics_rate'] * 0.05))  # 50 ms of physics a callback
        self._wall_start = time.monotonic()
        self.add_on_set_parameters_callback(self._check_rtf)

        names = list(p['joint_names'])
        self._pub_state = self.create_publisher(JointState, 'joint_states', OUTPUT_QOS)
        self._pub_fault = self.create_publisher(JointState, '~/true_fault', OUTPUT_QOS)
        self._pub_dist = (self.create_publisher(JointState, '~/true_disturbance', OUTPUT_QOS)
                          if rt.has_disturbance else None)
        # the simulated state itself, when joint_states carries what the sensors read
        self._pub_true = (None if rt.sensors.exact else
                          self.create_publisher(JointState, '~/true_joint_states', OUTPUT_QOS))
        # Reused messages: rclpy serialises at publish(), so this is safe and saves allocations.
        self._state_msg, self._truth_msg = JointState(name=names), JointState(name=names)
        self._pub_clock = self.create_publisher(ClockMsg, '/clock', 10) if self._sim_time \
            else None
        self.finished = Future()  # done at `duration` or at a safety stop; run_node returns
        # The pacing clock: ROS time in wall mode, the steady clock when we are the time source.
        self._pace_clock = Clock(clock_type=ClockType.STEADY_TIME) if self._sim_time \
            else self.get_clock()
        self.mode.start(self._pace_clock.now().nanoseconds)
        self.start_stamp_ns = 0 if self._sim_time else self.get_clock().now().nanoseconds
        # the plant's time origin, for a controller that (re)starts mid-run: latched, and
        # repeated every second (rclpy's EventsExecutor can miss a latched copy)
        self._pub_origin = self.create_publisher(TimeReference, '~/origin', lockstep.JOIN_QOS)
        self._origin_msg = TimeReference(source=self.get_name(),
                                         time_ref=ns_to_stamp(self.start_stamp_ns))
        # waiting for a controller, plant time 0 is not known yet: announced when it is
        self._origin_known = not (p['wait_for_controller'] and not self._sim_time
                                  and not self._lockstep)
        self._publish_origin()
        self.create_timer(1.0, self._publish_origin,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._awaiting_ns = None
        # a dead controller is seen within the liveliness lease (ftc_common.qos), not only
        # by the command timeout (which cannot tell a dead controller from a slow one)
        timed = p['timed_commands'] and not self._lockstep
        command_topic = ('/ftc_controller/command_stamped' if self._lockstep or timed
                         else '/ftc_controller/commands')
        self._command_watch = PeerWatch(self, command_topic)
        if not self._lockstep:  # (in lockstep a dead controller stalls the round: no watch)
            self._command_watch.watch(JointState if timed else Float64MultiArray)
        if self._lockstep:
            self._sub_command = self.create_subscription(
                JointState, command_topic, self._on_stamped_command, COMMAND_QOS,
                event_callbacks=self._command_watch.callbacks)
            self._barrier = lockstep.Barrier(self, p['lockstep_participants'])
            self._settle, self._ready_since = p['lockstep_settle'], None
            self._timer = self.create_timer(0.05, self._lockstep_startup,
                                            clock=self._pace_clock)
        else:
            # raw: a command is read from its bytes, so a flood of bad ones costs no messages
            self._sub_command = self.create_subscription(
                JointState if timed else Float64MultiArray, command_topic,
                self._on_timed_command if timed else self._on_command, COMMAND_QOS, raw=True,
                event_callbacks=self._command_watch.callbacks)
            period = self.mode.timer_period()
            if p['wait_for_controller'] and not self._sim_time:
                self._timer = self.create_timer(
                    0.02, lambda: self._await_controller(period),
                    clock=Clock(clock_type=ClockType.STEADY_TIME))
            else:
                self._timer = self.create_timer(period, self._on_timer, clock=self._pace_clock)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'])
        self.get_logger().info(
            f"plant: {p['physics_rate']:g} Hz physics, {p['publish_rate']:g} Hz joint_states, "
            f"fault case {p['fault_case']}"
            + (f" ({p['fault_case3_form']})" if p['fault_case'] == 3 else '')
            + f', {self.mode.describe()}'
            + (f", stops at t = {p['duration']:g} s" if p['duration'] > 0 else ''))

    def _publish_origin(self) -> None:
        if not self._origin_known:
            return
        self._origin_msg.header.stamp = self.get_clock().now().to_msg()
        self._pub_origin.publish(self._origin_msg)

    # -- parameters -----------------------------------------------------------------------
    def _check_rtf(self, params) -> SetParametersResult:
        for prm in params:
            reason = self.mode.refusal(prm.value) if prm.name == 'real_time_factor' else None
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _apply(self, name: str, value) -> None:
        if name == 'real_time_factor':
            self.mode.set_real_time_factor(value, self._pace_clock.now().nanoseconds,
                                           self.sim.counters.steps)
            self._timer.timer_period_ns = int(1e9 * self.mode.timer_period())
        else:
            setattr(self.sim, SPEC[name].live, value)

    # -- free-running modes ---------------------------------------------------------------
    def _on_command(self, data: bytes) -> None:
        try:
            torques = cdr.float64_multiarray(data)
        except cdr.CdrError as exc:
            self._rejected(self.sim.reject_command(f'not a Float64MultiArray ({exc})'),
                           '/ftc_controller/commands')
            return
        self._set_command(torques, '/ftc_controller/commands')

    def _on_timed_command(self, data: bytes) -> None:
        try:
            msg = cdr.joint_state(data)
        except cdr.CdrError as exc:
            self._rejected(self.sim.reject_command(f'not a JointState ({exc})'))
            return
        if not len(msg.effort):
            return  # the controller's tick sent no command (its stamped record says so)
        reason = self.runtime.set_timed_command(
            msg.effort, (msg.stamp_ns - self.start_stamp_ns) * 1e-9)
        if reason is not None:
            self._rejected(reason)

    def _set_command(self, torques, topic: str) -> None:
        reason = self.runtime.set_command(torques)
        if reason is not None:
            self._rejected(reason, topic)

    def _rejected(self, reason: str, topic: str = '/ftc_controller/command_stamped') -> None:
        self._warn_rejected(f'dropped command on {topic}: {reason} '
                            f'({self.sim.counters.commands_rejected} so far)')

    def _on_timer(self) -> None:
        if self.finished.done():
            return
        steps = self.sim.counters.steps
        due = self.mode.steps_due(self._pace_clock.now().nanoseconds, steps,
                                  self.runtime.decimation)
        self.runtime.max_lag_steps = max(self.runtime.max_lag_steps, due - steps - 1)
        for _ in range(min(due - steps, self._max_steps)):
            self._publish_due()
            self.runtime.step()
            if self._after_step():
                return

    def _await_controller(self, period: float) -> None:
        if self._sub_command.get_publisher_count() < 1:
            self.get_logger().info('waiting for a command publisher', throttle_duration_sec=5.0)
            return
        self._timer.cancel()
        self.start_stamp_ns = self.get_clock().now().nanoseconds
        self.mode.start(self.start_stamp_ns)
        self._origin_msg.time_ref = ns_to_stamp(self.start_stamp_ns)
        self._origin_known = True
        self._publish_origin()
        self.get_logger().info('a command publisher is connected: plant time starts')
        self._timer = self.create_timer(period, self._on_timer, clock=self._pace_clock)

    # -- lockstep -------------------------------------------------------------------------
    def _lockstep_startup(self) -> None:
        ready = self._barrier.complete() and self._sub_command.get_publisher_count() >= 1
        if not ready:
            self._ready_since = None
            missing = sorted(self._barrier.missing) + (
                [] if self._sub_command.get_publisher_count() else ['a command publisher'])
            self.get_logger().info(f'lockstep: waiting for {", ".join(missing)}',
                                   throttle_duration_sec=5.0)
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
            self.get_logger().info(f'lockstep: {sorted(self._barrier.joined)} joined; '
                                   f'starting in {self._settle:g} s')
        if now - self._ready_since >= self._settle:
            self._timer.cancel()
            self._lockstep_publish()

    def _lockstep_publish(self) -> None:
        self._publish_due()
        self._awaiting_ns = self.start_stamp_ns + seconds_to_ns(self.sim.t)

    def _on_stamped_command(self, msg: JointState) -> None:
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if self._awaiting_ns is None or stamp_ns != self._awaiting_ns:
            self.runtime.unexpected_commands += 1
            self._warn_unexpected(f'lockstep: command for t = {stamp_ns * 1e-9:.3f} s not '
                                  'awaited; ignored')
            return
        self._awaiting_ns = None
        self.runtime.lockstep_round(msg.effort, self._publish, self._rejected)
        if not self._after_step():
            self._lockstep_publish()

    # -- output ---------------------------------------------------------------------------
    def _publish_due(self) -> None:
        e = self.runtime.emission()
        if e is not None:
            self._publish(e)

    def _publish(self, e) -> None:
        stamp = ns_to_stamp(self.start_stamp_ns + seconds_to_ns(e.t))
        if e.sample is not None:
            if self._pub_clock is not None:
                self._pub_clock.publish(ClockMsg(clock=stamp))
            x, applied = e.sample
            msg = self._state_msg
            msg.header.stamp = stamp
            msg.position = [float(x[0]), float(x[1])]
            msg.velocity = [float(x[2]), float(x[3])]
            msg.effort = [float(applied[0]), float(applied[1])]
            self._pub_state.publish(msg)
            if e.true_state is not None:
                x = e.true_state
                msg.position = [float(x[0]), float(x[1])]
                msg.velocity = [float(x[2]), float(x[3])]
                self._pub_true.publish(msg)
        for pub, value in ((self._pub_fault, e.fault), (self._pub_dist, e.disturbance)):
            if value is not None and pub is not None:
                self._truth_msg.header.stamp = stamp
                self._truth_msg.effort = [float(v) for v in value]
                pub.publish(self._truth_msg)

    def _after_step(self) -> bool:
        """The run policy after a step; True when the run is over."""
        rt, t = self.runtime, self.sim.t
        if rt.finished:
            if rt.state == 'safety_stop':
                self.get_logger().error(rt.reason)
            self._finish()
            return True
        if self._progress_period > 0.0 and t >= self._next_progress - 0.5 * self.sim.h:
            self._next_progress += self._progress_period
            self.get_logger().info(f'plant time {t:.3f} s, '
                                   f'{time.monotonic() - self._wall_start:.1f} s wall')
            self._write_status()
        return False

    def _finish(self) -> None:
        if self.finished.done():
            return
        self._diag.publish()
        self._write_status()
        self.get_logger().info(self.runtime.summary())
        self.finished.set_result(True)

    def _write_status(self) -> None:
        if self._status_file is not None:
            # with the ROS time of plant time 0, to put plant times on the clock
            self._status_file.put({**self.runtime.status().to_dict(),
                                   'start_stamp_ns': self.start_stamp_ns})

    def close(self) -> None:
        """At shutdown (run_node): a run stopped before its end says so, on disk before the
        process ends."""
        self.runtime.interrupt()
        self._write_status()
        if self._status_file is not None:
            self._status_file.close()

    def _diagnostics(self):
        level, message, values = self.runtime.health(self._command_watch.dead)
        yield status('manip_plant: physics', OK if level == 0 else WARN, message, {
            **values, 'start_stamp_ns': self.start_stamp_ns, 'lockstep': self._lockstep,
            **self._command_watch.values('command'),
            'status_file_error': '' if self._status_file is None or
            self._status_file.error is None else str(self._status_file.error),
        }, hardware_id='manip_plant')


def main(args=None) -> int:
    return run_node(PlantNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
