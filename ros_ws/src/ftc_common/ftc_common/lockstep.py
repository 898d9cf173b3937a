"""Lockstep sim time: one protocol, owned by the plant. Results then depend on the scenario
only, never on how fast the machine is or how the middleware schedules.

Roles and messages (sensor_msgs/TimeReference; `source` names the sender):
- The plant owns the clock. Before t = 0 it waits until every node named in its
  `lockstep_participants` has *joined* (published its name on /lockstep/join, reliable and
  transient-local, once the node's own inputs are connected) and its command input is
  connected, plus a settle time for the writers' side of discovery. Nobody counts
  subscriptions of others.
- Tick k: the plant publishes /clock = t_k and then the sample stamped t_k, and steps on only
  when the controller's answer for t_k (/ftc_controller/command_stamped, stamp t_k) arrives.
  /clock sets the nodes' ROS clocks (use_sim_time), which bound the stamps they accept and
  tell the controller a stalled relay (no ready(k) while /clock is past its last tick); no
  tick is taken from it.
- The relay answers every tick on /lockstep/ready: header.stamp = t_k, time_ref = the stamp of
  the newest sample it has released by t_k (negative: none yet). The sample stamped t_k is its
  tick: on its arrival (a later one cannot be due before t_k) it releases, then answers.
- The controller's tick k is the relay's ready(k): it computes it once it also has the sample
  that ready names and that sample's fault estimate (ControllerRuntime.lockstep_ready); its
  command is its answer. It need not know td.
- The observer answers implicitly: its estimate is stamped with the sample it refers to.
"""
from __future__ import annotations

from typing import Callable, Iterable

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import TimeReference

from .stamps import ns_to_stamp, stamp_to_ns

JOIN_TOPIC = '/lockstep/join'
READY_TOPIC = '/lockstep/ready'
JOIN_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
READY_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
JOIN_PERIOD = 0.25  # s, steady clock


class Participant:
    """Joins the lockstep of the plant once `connected()` holds (checked every 50 ms on the
    steady clock): the node's own inputs have their publishers. The join is then repeated
    every `JOIN_PERIOD` s: a plant that starts later hears it (the transient-local copy alone
    is not enough: rclpy's EventsExecutor misses data that arrived before it listened)."""

    def __init__(self, node: Node, connected: Callable[[], bool]) -> None:
        self._node = node
        self._connected = connected
        self.joined = False
        self._pub = node.create_publisher(TimeReference, JOIN_TOPIC, JOIN_QOS)
        self._timer = node.create_timer(0.05, self._check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check(self) -> None:
        if self.joined:
            self._pub.publish(self._msg)
            return
        if not self._connected():
            return
        self.joined = True
        self._msg = TimeReference(source=self._node.get_name())
        self._pub.publish(self._msg)
        self._timer.timer_period_ns = int(JOIN_PERIOD * 1e9)
        self._timer.reset()
        self._node.get_logger().info('lockstep: inputs connected; joined')


class Barrier:
    """The plant's side of the start: which of the named participants have joined."""

    def __init__(self, node: Node, participants: Iterable[str]) -> None:
        self.expected = set(participants)
        self.joined: set[str] = set()
        node.create_subscription(TimeReference, JOIN_TOPIC, self._on_join, JOIN_QOS)

    def _on_join(self, msg: TimeReference) -> None:
        self.joined.add(msg.source)

    @property
    def missing(self) -> set[str]:
        return self.expected - self.joined

    def complete(self) -> bool:
        return not self.missing


class ReadyPublisher:
    """The relay's ready(k) answers."""

    def __init__(self, node: Node) -> None:
        self._pub = node.create_publisher(TimeReference, READY_TOPIC, READY_QOS)
        self._msg = TimeReference(source=node.get_name())

    def publish(self, tick_ns: int, released_through_ns: int) -> None:
        self._msg.header.stamp = ns_to_stamp(tick_ns)
        self._msg.time_ref = ns_to_stamp(released_through_ns)
        self._pub.publish(self._msg)


def subscribe_ready(node: Node, callback: Callable[[int, int], None]):
    """callback(tick_ns, released_through_ns) for every ready(k)."""
    return node.create_subscription(
        TimeReference, READY_TOPIC,
        lambda m: callback(stamp_to_ns(m.header.stamp), stamp_to_ns(m.time_ref)), READY_QOS)
