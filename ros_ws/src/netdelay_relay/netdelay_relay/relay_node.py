"""relay_node: imposes the network delay td on one topic, any message type.

Subscribes `input_topic` raw (serialized; never deserialized) and republishes each message on
`output_topic` unchanged (content and header stamp) once the delay line releases it: on one
timer re-armed to the next release, or, in lockstep, at each tick of the plant, which is the
arrival of the plant's sample of that tick (ftc_common.lockstep; no /clock needed). One
instance relays one topic. Behaviour is in netdelay_relay.runtime, parameters in
netdelay_relay.params.
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ftc_common import lockstep
from ftc_common.diagnostics import DiagnosticsPublisher, status
from ftc_common.msgtypes import import_message_type
from ftc_common.params import declare_spec
from ftc_common.qos import LIVE_WRITER_QOS
from ftc_common.spin import run_node

from .params import SPEC
from .runtime import RelayRuntime


class RelayNode(Node):
    """The network: holds each message `delay` seconds (plus jitter), may drop some."""

    def __init__(self, **kwargs) -> None:
        super().__init__('relay', **kwargs)
        p = declare_spec(self, SPEC, lambda name, v: self.runtime.set_live(name, v))
        self.runtime = RelayRuntime(p)
        self.line = self.runtime.line
        self.add_on_set_parameters_callback(self._check_change)
        self._input, self._output = p['input_topic'], p['output_topic']
        self._type_name = p['message_type']
        self._clock = (Clock(clock_type=ClockType.SYSTEM_TIME) if p['use_wall_clock']
                       else self.get_clock())
        self._wall = p['use_wall_clock'] or not self.get_parameter('use_sim_time').value
        self._stopping = False
        self._qos = QoSProfile(depth=p['qos_depth'], reliability=ReliabilityPolicy.RELIABLE)
        self._pub = self._sub = None
        self._resets_seen = 0
        # One timer for the whole queue, re-armed to the next due time (never one per message).
        self._due_timer = self.create_timer(3600.0, self._on_due, clock=self._clock,
                                            autostart=False)
        if self.runtime.lockstep:
            self._ready = lockstep.ReadyPublisher(self)
            lockstep.Participant(self, lambda: self._sub is not None
                                 and self._sub.get_publisher_count() > 0)
        self._discovery_timer = None
        if self._type_name:
            self._connect(import_message_type(self._type_name))
        else:
            self._discovery_timer = self.create_timer(
                0.1, self._discover_type, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._diag = DiagnosticsPublisher(  # in lockstep stamped with its time, as _now
            self, self._diagnostics, p['diagnostics_period'],
            (lambda: self.runtime.newest_in_ns) if self.runtime.lockstep else None)
        self.get_logger().info(
            f"relay {self._input} -> {self._output}: delay {p['delay']:g} s, jitter "
            f"{p['jitter']:g} s, drop {p['drop_probability']:g}, max_queue "
            f"{self.line.max_queue}, {'wall clock' if p['use_wall_clock'] else 'ROS clock'}, "
            f"from {p['reference_time']}" + (', lockstep' if self.runtime.lockstep else ''))

    def _check_change(self, params) -> SetParametersResult:
        for prm in params:
            if prm.name in SPEC and not SPEC[prm.name].read_only:
                reason = self.runtime.check_change(prm.name, prm.value)
                if reason:
                    return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    # -- set-up ---------------------------------------------------------------------------
    def _discover_type(self) -> None:
        types = dict(self.get_topic_names_and_types()).get(self.resolve_topic_name(self._input))
        if not types:
            return
        if len(types) > 1:
            self.get_logger().error(f'{self._input} has several types {types}; set message_type',
                                    throttle_duration_sec=5.0)
            return
        self.destroy_timer(self._discovery_timer)
        self._discovery_timer = None
        self._type_name = types[0]
        self._connect(import_message_type(types[0]))

    def _connect(self, msg_type) -> None:
        # the output offers the graph's liveliness lease (ftc_common.qos): its readers see a
        # dead relay within it
        self._pub = self.create_publisher(msg_type, self._output, QoSProfile(
            depth=self._qos.depth, reliability=ReliabilityPolicy.RELIABLE,
            liveliness=LIVE_WRITER_QOS.liveliness,
            liveliness_lease_duration=LIVE_WRITER_QOS.liveliness_lease_duration))
        self._sub = self.create_subscription(msg_type, self._input, self._on_message, self._qos,
                                             raw=True)
        self.get_logger().info(f'relaying {self._type_name}')

    @property
    def connected(self) -> bool:
        return self._sub is not None

    def taken(self) -> int:
        """How many messages the relay has taken (ftc_common.spin.drain reads the rest of what
        its input holds on a stop before stop_input): the delay line's and the bad ones."""
        return self.line.counters.received + self.runtime.bad_messages

    def stop_input(self) -> None:
        """Take no more messages (a stopping relay sends what it holds, nothing newer)."""
        self._stopping = True

    def pending(self) -> float | None:
        """Seconds until the last message the relay holds is due (0 when it is already), or
        None when it holds none, or holds them for a clock that stops with the graph
        (lockstep, sim time): what a stopped relay waits for, so that a normal shutdown on
        the wall clock still releases every message it took, each at its time
        (ftc_common.spin.run_node)."""
        if not len(self.line) or self.runtime.lockstep or not self._wall:
            return None
        return max(self.line.last_release() - self._now(), 0.0)

    # -- data path ------------------------------------------------------------------------
    def _now(self) -> float:
        if self.runtime.lockstep:  # the tick of the newest sample
            return max(self.runtime.newest_in_ns, 0) * 1e-9
        return self._clock.now().nanoseconds * 1e-9

    def _lockstep_step(self) -> None:
        out, ready = self.runtime.lockstep_step()
        for data in out:
            self._pub.publish(data)
        if ready is not None:
            self._ready.publish(ready.tick_ns, ready.released_through_ns)

    def _on_message(self, data: bytes) -> None:
        if self._stopping:
            return  # arrived after the stop and its drain: not taken, as after the exit
        was_empty = len(self.line) == 0
        head = self.line.next_release()
        release = self.runtime.push(data, self._now())
        self._check_time_reset()
        if self.runtime.lockstep:
            self._lockstep_step()
        elif release is not None:
            if self.line.has_due(self._now()):
                # already due (delay 0, or a sim clock ahead of the stamp): a timer would wait
                # for the next clock tick
                self._on_due()
            elif was_empty or release < head:
                self._arm(release)

    def _on_due(self) -> None:
        now = self._now()
        for data in self.runtime.pop_due(now):
            self._pub.publish(data)
        self._check_time_reset()
        head = self.line.next_release()
        if head is None:
            self._due_timer.cancel()
        else:
            self._arm(head, now)

    def _arm(self, release: float, now: float | None = None) -> None:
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
        level, message, values = self.runtime.health()
        if not self.connected:
            level, message = 1, 'waiting for a publisher of ' + self._input
        yield status(f'netdelay_relay: {self.get_name()}', level, message, {
            'input_topic': self._input, 'output_topic': self._output,
            'message_type': self._type_name, **values}, hardware_id='netdelay_relay')


def main(args=None) -> int:
    return run_node(RelayNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
