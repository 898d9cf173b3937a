"""controller_node: the fault-tolerant controller on the delayed joint states.

Subscribes the delayed JointState (`input_topic`), the fault estimate (the observer's, or
the plant's true fault for oracle experiments) and, with model_source observer, the learned
model (/fault_observer/model); publishes /ftc_controller/commands
(std_msgs/Float64MultiArray, 2 torques [N m]) at `control_rate` while anybody reads it (a
lockstep plant does not), and each tick's command once more with the tick time on
/ftc_controller/command_stamped (sensor_msgs/JointState: effort = u [N m], position =
q_des(t) [rad], velocity = dq_des(t) [rad/s] of the reference tracked at the tick time t; all
three empty = no command at that tick; the plant reads effort only, the reference is there
for plots). In lockstep (ftc_common.lockstep) a tick per ready(k) of the relay (which answers
every tick of the plant), computed when ControllerRuntime.lockstep_ready says its inputs are
in. Behaviour is in ftc_controller.runtime; parameters in ftc_controller.params.
"""
from __future__ import annotations

import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray

from ftc_common import cdr, lockstep
from ftc_common.diagnostics import DiagnosticsPublisher, status
from ftc_common.guard import CallbackGuard
from ftc_common.joint_state import parse_joint_state_cdr
from ftc_common.params import declare_spec
from ftc_common.liveliness import PeerWatch
from ftc_common.qos import OUTPUT_QOS, STATE_QOS
from ftc_common.spin import run_node
from ftc_common.stamps import ns_to_stamp, stamp_to_ns
from ftc_common.throttle import Throttled

from .params import SPEC
from .runtime import ControllerRuntime

#: the observer's learned model (fault_observer learn_model): position = theta
MODEL_TOPIC = '/fault_observer/model'
FAULT_TOPICS = {'oracle': '/plant/true_fault', 'delayed_oracle': '/plant/true_fault',
                'observer': '/fault_observer/fault_estimate'}


class ControllerNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('ftc_controller', **kwargs)
        p = declare_spec(self, SPEC, lambda name, v: setattr(self.runtime, SPEC[name].live, v))
        self.runtime = ControllerRuntime(p)
        guard = self.guard = CallbackGuard(self)
        self._warn_dropped = Throttled(self.get_logger().warn)
        self._warn_no_command = Throttled(self.get_logger().warn)
        self._names = list(p['joint_names'])
        self._lockstep = p['lockstep']
        # dead writers of the samples or of the estimate are seen within the liveliness
        # lease (ftc_common.qos); a dead estimate writer makes the estimate stale at once. Not
        # in lockstep: a dead peer stalls the tick there, which lockstep_timeout reports, and a
        # watch is a second reader taking every sample again (ftc_common.liveliness)
        self._sample_watch = PeerWatch(self, p['input_topic'])
        if not self._lockstep:
            self._sample_watch.watch(JointState)
        self._estimate_watch = None
        # raw: a sample is read from its bytes, so a flood of bad ones costs no messages
        inputs = [self.create_subscription(JointState, p['input_topic'],
                                           guard(self._on_sample), STATE_QOS, raw=True,
                                           event_callbacks=self._sample_watch.callbacks)]
        if self.runtime.fault_source in FAULT_TOPICS:
            topic = FAULT_TOPICS[self.runtime.fault_source]
            self._estimate_watch = PeerWatch(self, topic, guard(self._on_estimate_liveliness))
            if not self._lockstep:
                self._estimate_watch.watch(JointState)
            inputs.append(self.create_subscription(
                JointState, topic, guard(self._on_fault_torque), STATE_QOS, raw=True,
                event_callbacks=self._estimate_watch.callbacks))
        if self.runtime.learned:
            inputs.append(self.create_subscription(
                JointState, MODEL_TOPIC, guard(self._on_model), STATE_QOS, raw=True))
        if p['time_origin'] < 0.0:
            self.create_subscription(TimeReference, '/plant/origin', guard(self._on_origin),
                                     lockstep.JOIN_QOS)
        self._pub = self.create_publisher(Float64MultiArray, '/ftc_controller/commands',
                                          OUTPUT_QOS)
        self._pub_stamped = self.create_publisher(
            JointState, '/ftc_controller/command_stamped', OUTPUT_QOS)
        self._pending_ns = None        # lockstep: the tick awaiting its inputs
        self._pending_released_ns = -1  # lockstep: the newest stamp its ready(k) names
        if self._lockstep:
            if not self.get_parameter('use_sim_time').value:
                raise ValueError('lockstep needs use_sim_time: true (the plant drives /clock)')
            # the relay's ready(k) is the tick (and an input): joined once it is connected,
            # and /clock's (the ROS clock the stamps are bounded against follows it)
            inputs.append(lockstep.subscribe_ready(self, guard(self._on_ready)))
            lockstep.Participant(self, lambda: all(s.get_publisher_count() for s in inputs)
                                 and self.count_publishers('/clock') > 0)
            self._timeout = p['lockstep_timeout']
            self._last_tick_ns = -1
            self._clock_ahead_since = None  # since when the plant's clock is past our tick
            self.create_timer(0.1, self._check_stall,
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            # a tick is taken when a sample makes one due, and by the timer when samples stop
            # (its stale rule): a flood of messages delays a timer in rclpy's executors, not
            # the sample that comes with it
            self._last_tick_ns = 0
            self.create_timer(1.0 / p['control_rate'], guard(self._on_timer))
        self._diag = DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'])
        source = self.runtime.fault_source
        self.get_logger().info(
            f"{p['controller']} ({p['feedforward']}), delay compensation "
            f"{p['delay_compensation']}, {p['control_rate']:g} Hz, f_hat "
            f"{source.upper() + ' (true fault)' if 'oracle' in source else source}")

    @property
    def counters(self):
        return self.runtime.counters

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_sample(self, data: bytes) -> None:
        now_ns = self.get_clock().now().nanoseconds  # read once: the bound and the tick
        parsed = parse_joint_state_cdr(data, self._names)
        reason = (self.runtime.drop(parsed) if isinstance(parsed, str) else
                  self.runtime.on_sample(*parsed, now_ns * 1e-9))
        if reason:
            self._warn_dropped(f'dropped sample: {reason}')
        elif self._lockstep:
            self._try_tick()
        elif now_ns - self._last_tick_ns >= 0.9 * self.runtime.period_ns:
            self._on_timer(now_ns)

    def _on_origin(self, msg: TimeReference) -> None:
        t_ns = stamp_to_ns(msg.time_ref)
        if self.runtime.set_origin(t_ns * 1e-9, self._now(), t_ns):
            self.get_logger().info(f'plant time origin: {self.runtime.origin:.3f} s')

    def _on_estimate_liveliness(self, alive: int) -> None:
        self.runtime.estimate_writer_dead = self._estimate_watch.dead
        if self.runtime.estimate_writer_dead:
            self.get_logger().warn('the fault estimate writer is dead: stale-estimate policy '
                                   f'{self.runtime.stale_estimate_policy!r} until it is back')

    def _on_fault_torque(self, data: bytes) -> None:
        try:
            msg = cdr.joint_state(data)
        except cdr.CdrError:
            self.runtime.counters.estimates_dropped += 1
            return
        if self.runtime.on_fault_torque(msg.stamp_ns, msg.effort, self._now()) \
                and self._lockstep:
            self._try_tick()

    def _on_model(self, data: bytes) -> None:
        try:
            msg = cdr.joint_state(data)
        except cdr.CdrError:
            self.runtime.counters.models_dropped += 1
            return
        if self.runtime.on_model(msg.stamp_ns, msg.position):
            if self._lockstep:
                self._try_tick()
        else:
            self._warn_dropped('dropped a learned model: wrong length, non-finite, out of '
                               'order or no arm has it')

    # -- lockstep -----------------------------------------------------------------------
    def _on_ready(self, tick_ns: int, released_through_ns: int) -> None:
        if tick_ns <= self._last_tick_ns:
            return  # answered already (after a stall, without it)
        if self._pending_ns is not None:  # a tick the plant did not wait for
            self._tick(self._pending_ns)
        self._pending_ns, self._pending_released_ns = tick_ns, released_through_ns
        self._pending_since = time.monotonic()
        self._try_tick()

    def _try_tick(self) -> None:
        t = self._pending_ns
        if t is not None and self.runtime.lockstep_ready(t, self._pending_released_ns):
            self._tick(t)

    def _check_stall(self) -> None:
        if self._pending_ns is None:
            # no ready(k) within the timeout although the plant's clock moved past the last
            # tick: the relay stalls; the clock's tick is then the stalled one
            now_ns = self.get_clock().now().nanoseconds
            if now_ns <= max(self._last_tick_ns, 0):  # (0: no /clock yet, or t = 0)
                self._clock_ahead_since = None
            elif self._clock_ahead_since is None:
                self._clock_ahead_since = time.monotonic()
            elif time.monotonic() - self._clock_ahead_since > self._timeout:
                self._pending_ns, self._pending_released_ns = now_ns, None
                self._pending_since = self._clock_ahead_since
        if self._pending_ns is not None and \
                time.monotonic() - self._pending_since > self._timeout:
            self.runtime.counters.lockstep_stalls += 1
            self.get_logger().error(
                f'lockstep: inputs for t = {self._pending_ns * 1e-9:.3f} s did not arrive '
                f'within {self._timeout:g} s (newest sample '
                f'{self.runtime.last_stamp_ns * 1e-9:.3f} s, estimate '
                f'{self.runtime.f_stamp_ns * 1e-9:.3f} s); ticking without them (this run is '
                'no longer deterministic)')
            self._tick(self._pending_ns)

    def _tick(self, t_ns: int) -> None:
        self._pending_ns, self._last_tick_ns, self._clock_ahead_since = None, t_ns, None
        self._command(t_ns, t_ns * 1e-9, t_ns * 1e-9)

    # -- wall clock ---------------------------------------------------------------------
    def _on_timer(self, now_ns: int | None = None) -> None:
        if now_ns is None:
            now_ns = self.get_clock().now().nanoseconds
        if now_ns - self._last_tick_ns < 0.5 * self.runtime.period_ns:
            return  # a sample took this tick already
        self._last_tick_ns = now_ns
        t_ns = self.runtime.wall_tick_ns(now_ns)
        if t_ns is not None:
            self._command(t_ns, t_ns * 1e-9, self.runtime.last_rx)

    def _command(self, t_ns: int, now: float, last_rx) -> None:
        # (t_ns: exact plant times once the origin is announced; lockstep announces none)
        out = self.runtime.tick(now, last_rx, t_ns)
        if out.reason.startswith('diverged:'):
            self.get_logger().error(out.reason)
        elif out.reason.startswith('no command'):
            self._warn_no_command(out.reason)
        msg = JointState(name=self._names)
        msg.header.stamp = ns_to_stamp(t_ns)
        if out.u is not None:
            u = [float(out.u[0]), float(out.u[1])]
            if self._pub.get_subscription_count():  # (in lockstep the plant reads the stamped)
                self._pub.publish(Float64MultiArray(data=u))
            msg.effort = u
            # the tick keeps no desired sample (with the predictor the law's is at t_act, not
            # t): the reference it tracks, at the tick's plant time, as runtime.tick takes it
            q_des, dq_des, _ = self.runtime.loop.trajectory.sample(
                now - max(self.runtime.origin, 0.0))
            msg.position = [float(q_des[0]), float(q_des[1])]
            msg.velocity = [float(dq_des[0]), float(dq_des[1])]
        self._pub_stamped.publish(msg)

    def _diagnostics(self):
        level, message, values = self.runtime.health(self._now())
        if self.guard.total:
            level, message = max(level, 1), f'callback errors: {self.guard.last}'
        watches = self._sample_watch.values('sample')
        if self._estimate_watch is not None:
            watches.update(self._estimate_watch.values('estimate'))
        if self._sample_watch.dead:
            level, message = max(level, 1), 'sample writer (relay) not alive; ' + message
        yield status('ftc_controller', level, message, {
            **values, **watches, 'lockstep': self._lockstep,
            'callback_errors': self.guard.total}, hardware_id='ftc_controller')


def main(args=None) -> int:
    return run_node(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
