"""relay_node: imposes the network delay td on one topic, any message type.

Subscribes `input_topic` raw (serialized; never deserialized) and republishes each message on
`output_topic` unchanged (content and header stamp) once the delay line releases it. One
instance relays one topic; run several instances (each with its own node name) for several
topics. Parameter names follow topic_tools' delay/throttle nodes (input_topic, output_topic,
delay, use_wall_clock).
"""
from __future__ import annotations

import struct

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.msgtypes import import_message_type
from ftc_common.params import declare
from ftc_common.spin import run_node
from ftc_common.stamps import stamp_to_ns

from .delay_line import DelayLine, DelayLineError, default_max_queue, validate_delay_model

REFERENCE_TIMES = ('arrival', 'header_stamp')
RUNTIME_PARAMS = ('delay', 'jitter', 'drop_probability')


def cdr_header_stamp(data: bytes) -> float:
    """Seconds of the std_msgs/Header stamp that opens a CDR-serialized message."""
    if len(data) < 12:
        raise ValueError('message too short to hold a header stamp')
    fmt = '<iI' if data[1] & 1 else '>iI'
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec + nanosec * 1e-9


class RelayNode(Node):
    """The network: holds each message `delay` seconds (plus jitter), may drop some."""

    def __init__(self, **kwargs) -> None:
        super().__init__('relay', **kwargs)
        self._input = declare(self, 'input_topic', '/joint_states', 'topic to delay',
                              read_only=True)
        self._output = declare(self, 'output_topic', '/joint_states_delayed',
                               'topic to publish the delayed messages on', read_only=True)
        self._type_name = declare(self, 'message_type', '',
                                  "e.g. 'sensor_msgs/msg/JointState'; '' = take it from the "
                                  'graph once a publisher of input_topic appears',
                                  read_only=True)
        delay = declare(self, 'delay', 0.5, 'td [s]', min_value=0.0, max_value=3600.0)
        jitter = declare(self, 'jitter', 0.0,
                         'bound of the jitter [s]: uniform on [-jitter, jitter], <= delay',
                         min_value=0.0, max_value=3600.0)
        drop = declare(self, 'drop_probability', 0.0, 'probability that a message is lost',
                       min_value=0.0, max_value=1.0)
        preserve = declare(self, 'preserve_order', True, 'jitter never reorders messages',
                           read_only=True)
        expected_rate = declare(self, 'expected_rate', 1000.0,
                                'input rate [Hz] that sizes the default max_queue',
                                read_only=True, min_value=1e-3, max_value=1e6)
        max_queue = declare(self, 'max_queue', 0,
                            'most messages held; beyond it the oldest is dropped (0 = '
                            '2 (delay + jitter) expected_rate + 100)', read_only=True,
                            min_value=0, max_value=10**8)
        seed = declare(self, 'seed', 0, 'seed of jitter and loss', read_only=True, min_value=0,
                       max_value=2**31 - 1)
        self._use_wall_clock = declare(self, 'use_wall_clock', False,
                                       'time the delay on the system clock, not the ROS clock '
                                       '(which follows /clock under use_sim_time)',
                                       read_only=True)
        self._reference = declare(self, 'reference_time', 'arrival',
                                  "'arrival': delay from when the relay received it; "
                                  "'header_stamp': from its header stamp (deterministic in sim"
                                  ' time; the message must start with a std_msgs/Header)',
                                  read_only=True,
                                  additional_constraints=f'one of {REFERENCE_TIMES}')
        self._release_on_clock = declare(
            self, 'release_on_clock', False,
            'sim time: release what is due at each /clock message, read from a reliable '
            '/clock subscription of its own, instead of a timer (lockstep runs: no timer on '
            'the ROS clock is involved)', read_only=True)
        depth = declare(self, 'qos_depth', 1000, 'depth of the reliable in/out QoS',
                        read_only=True, min_value=1, max_value=100000)
        period = declare(self, 'diagnostics_period', 1.0, '/diagnostics period [s]',
                         read_only=True, min_value=0.01, max_value=3600.0)
        if self._reference not in REFERENCE_TIMES:
            raise ValueError(f'reference_time must be one of {REFERENCE_TIMES}, '
                             f'got {self._reference!r}')
        if max_queue == 0:
            max_queue = default_max_queue(delay, jitter, expected_rate)
        try:
            self.line = DelayLine(delay=delay, jitter=jitter, drop_probability=drop,
                                  preserve_order=preserve, max_queue=max_queue, seed=seed)
        except DelayLineError as exc:
            raise ValueError(str(exc)) from exc
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._clock = Clock(clock_type=ClockType.SYSTEM_TIME) if self._use_wall_clock \
            else self.get_clock()
        self._qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        self._pub = None
        self._sub = None
        self.bad_messages = 0
        self._resets_seen = 0
        # One timer for the whole queue, re-armed to the next due time (never one per message).
        self._due_timer = self.create_timer(3600.0, self._on_due, clock=self._clock,
                                            autostart=False)
        self._clock_now = 0.0  # release_on_clock: the last /clock received [s]
        if self._release_on_clock:
            from rosgraph_msgs.msg import Clock as ClockMsg
            self.create_subscription(ClockMsg, '/clock', self._on_clock, self._qos)
        self._discovery_timer = None
        if self._type_name:
            self._connect(import_message_type(self._type_name))
        else:
            self._discovery_timer = self.create_timer(
                0.1, self._discover_type, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._diag = DiagnosticsPublisher(self, self._diagnostics, period)
        self.get_logger().info(
            f'relay {self._input} -> {self._output}: delay {delay:g} s, jitter {jitter:g} s, '
            f'drop {drop:g}, max_queue {max_queue}, '
            f"{'wall clock' if self._use_wall_clock else 'ROS clock'}, from {self._reference}")

    # -- set-up ---------------------------------------------------------------------------
    def _discover_type(self) -> None:
        types = dict(self.get_topic_names_and_types()).get(self.resolve_topic_name(self._input))
        if not types:
            return
        if len(types) > 1:
            self.get_logger().error(f'{self._input} has several types {types}; set message_type',
                                    throttle_duration_sec=5.0)
            return
        self._discovery_timer.cancel()
        self.destroy_timer(self._discovery_timer)
        self._discovery_timer = None
        self._type_name = types[0]
        self._connect(import_message_type(types[0]))

    def _connect(self, msg_type) -> None:
        self._pub = self.create_publisher(msg_type, self._output, self._qos)
        self._sub = self.create_subscription(msg_type, self._input, self._on_message, self._qos,
                                             raw=True)
        self.get_logger().info(f'relaying {self._type_name}')

    @property
    def connected(self) -> bool:
        return self._sub is not None

    # -- parameters -----------------------------------------------------------------------
    def _validate_parameters(self, params) -> SetParametersResult:
        values = {n: getattr(self.line, n) for n in RUNTIME_PARAMS}
        values.update({p.name: p.value for p in params if p.name in RUNTIME_PARAMS})
        try:
            validate_delay_model(values['delay'], values['jitter'], values['drop_probability'],
                                 self.line.max_queue)
        except DelayLineError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        for p in params:
            if p.name in RUNTIME_PARAMS:
                setattr(self.line, p.name, p.value)

    # -- data path ------------------------------------------------------------------------
    def _now(self) -> float:
        if self._release_on_clock:
            return self._clock_now
        return self._clock.now().nanoseconds * 1e-9

    def _on_clock(self, msg) -> None:
        self._clock_now = stamp_to_ns(msg.clock) * 1e-9
        if self.line.has_due(self._clock_now):
            self._on_due()

    def _on_message(self, data: bytes) -> None:
        if self._reference == 'header_stamp':
            try:
                t = cdr_header_stamp(data)
            except ValueError:
                self.bad_messages += 1
                return
        else:
            t = self._now()
        was_empty = len(self.line) == 0
        head = self.line.next_release()
        release = self.line.push(data, t)
        self._check_time_reset()
        if release is None:
            return
        if self.line.has_due(self._now()):
            # already due (delay 0, or a sim clock ahead of the stamp): a timer would wait for
            # the next clock tick, which in lockstep never comes before this sample is used
            self._on_due()
        elif was_empty or release < head:
            self._arm(release)

    def _on_due(self) -> None:
        now = self._now()
        for data in self.line.pop_due(now):
            self._pub.publish(data)
        self._check_time_reset()
        head = self.line.next_release()
        if head is None:
            self._due_timer.cancel()
        else:
            self._arm(head, now)

    def _arm(self, release: float, now: float | None = None) -> None:
        if self._release_on_clock:
            return  # the next /clock message releases it
        delta_ns = int((release - (self._now() if now is None else now)) * 1e9)
        # Already due (or within a nanosecond): fire on the next spin, never recursively.
        self._due_timer.timer_period_ns = max(delta_ns, 1)
        self._due_timer.reset()

    def _check_time_reset(self) -> None:
        c = self.line.counters
        if c.time_resets != self._resets_seen:
            self._resets_seen = c.time_resets
            self.get_logger().warn(f'time went backwards: queue cleared '
                                   f'({c.cleared_by_time_reset} messages dropped so far)')

    def _diagnostics(self):
        c = self.line.counters
        dropped = c.dropped_by_bound + c.cleared_by_time_reset + self.bad_messages
        level = WARN if dropped or not self.connected else OK
        message = ('waiting for a publisher of ' + self._input if not self.connected
                   else 'messages lost outside the delay model' if dropped else 'relaying')
        yield status(f'netdelay_relay: {self.get_name()}', level, message, {
            'input_topic': self._input, 'output_topic': self._output,
            'message_type': self._type_name, 'delay': self.line.delay,
            'jitter': self.line.jitter, 'drop_probability': self.line.drop_probability,
            'received': c.received, 'released': c.released,
            'dropped_by_model': c.dropped_by_model, 'dropped_by_bound': c.dropped_by_bound,
            'cleared_by_time_reset': c.cleared_by_time_reset, 'time_resets': c.time_resets,
            'bad_messages': self.bad_messages, 'queue_length': len(self.line),
        }, hardware_id='netdelay_relay')


def main(args=None) -> int:
    return run_node(RelayNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
