"""ftc-flood: a hostile publisher for robustness tests. Floods every input topic of the
wall-clock graph with messages the nodes must drop and count (never integrate, never apply):

    ftc-flood [--rate HZ] [--seconds S] [--topics T,...] [--one-at-a-time] [--qos lease|default]

Per topic, at --rate each, cycling through its kinds of bad message (non-finite, huge, empty,
wrong length, names missing, names reordered with an old stamp, stamps in the past or future,
effort missing) plus, at a tenth of the rate, a std_msgs/String on the same topic name (a
wrong type, which DDS does not match to the nodes' readers). Prints what it sent as one JSON
object per topic and kind on stdout at the end; the rejections the nodes count must account
for it. --qos lease (default): the graph's own writer QoS (reliable, a liveliness lease, a deep
history: every message reaches every reader); --qos default: rclpy's QoSProfile(depth=10), as
a user's node or `ros2 topic pub` would offer (a reader that falls 10 messages behind loses the
oldest, so fewer may arrive than were sent). /plant/origin is latched: its writer is
transient-local in both.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from itertools import cycle

import rclpy
from rclpy.node import Node
from rclpy.duration import Infinite
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, TimeReference
from std_msgs.msg import Float64MultiArray, String

from ftc_common.lockstep import JOIN_QOS
from ftc_common.qos import LIVE_WRITER_QOS, Settled
from ftc_common.stamps import ns_to_stamp

NAMES = ['joint1', 'joint2']
NAN, INF = math.nan, math.inf


def _joint_state(now_ns: int, kind: str) -> JointState:
    """A JointState sample, wrong in the way `kind` says; a plausible one otherwise."""
    m = JointState(name=list(NAMES), position=[0.1, 0.2], velocity=[0.0, 0.0],
                   effort=[1.0, 2.0])
    stamp = now_ns
    if kind == 'nan':
        m.position = [NAN, 0.2]
    elif kind == 'inf':
        m.velocity = [INF, 0.0]
    elif kind == 'huge':
        m.position = [1e300, 0.2]
    elif kind == 'empty':
        m = JointState()
    elif kind == 'short':
        m.position, m.velocity, m.effort = [0.1], [0.0], [1.0]
    elif kind == 'names_missing':
        m.name = ['a', 'b']
    elif kind == 'names_reordered_old':
        m.name = list(reversed(NAMES))
        stamp = now_ns - 5_000_000_000
    elif kind == 'stamp_past':
        stamp = now_ns - 3600_000_000_000
    elif kind == 'stamp_future':
        stamp = now_ns + 3600_000_000_000
    elif kind == 'stamp_near_future':
        stamp = now_ns + 1_000_000_000
    elif kind == 'effort_missing':
        m.effort = []
    m.header.stamp = ns_to_stamp(max(stamp, 0))
    return m


def _estimate(now_ns: int, kind: str) -> JointState:
    """A fault estimate (N f_hat in effort), wrong in the way `kind` says."""
    m = JointState(name=list(NAMES), effort=[0.0, 0.0])
    stamp = now_ns
    if kind == 'nan':
        m.effort = [NAN, 0.0]
    elif kind == 'inf':
        m.effort = [0.0, -INF]
    elif kind == 'huge':
        m.effort = [1e12, 0.0]
    elif kind == 'short':
        m.effort = [1.0]
    elif kind == 'empty':
        m = JointState()
    elif kind == 'stamp_future':
        stamp = now_ns + 3600_000_000_000
    elif kind == 'stamp_past':
        stamp = now_ns - 3600_000_000_000
    m.header.stamp = ns_to_stamp(max(stamp, 0))
    return m


def _command(kind: str) -> Float64MultiArray:
    return Float64MultiArray(data={'nan': [NAN, 0.0], 'inf': [0.0, INF], 'huge': [1e12, -1e12],
                                   'empty': [], 'short': [1.0], 'long': [1.0, 2.0, 3.0]}[kind])


def _origin(now_ns: int, kind: str) -> TimeReference:
    m = TimeReference(source='plant')
    m.header.stamp = ns_to_stamp(now_ns)
    m.time_ref = ns_to_stamp(now_ns + 3600_000_000_000)  # 'future': after the clock
    return m


# topic -> (type, kinds, make(now_ns, kind))
FLOODS = {
    '/joint_states': (JointState, (
        'nan', 'inf', 'huge', 'empty', 'short', 'names_missing', 'names_reordered_old',
        'stamp_past', 'stamp_future', 'stamp_near_future', 'effort_missing'), _joint_state),
    '/joint_states_delayed': (JointState, (
        'nan', 'inf', 'huge', 'empty', 'short', 'names_missing', 'names_reordered_old',
        'stamp_past', 'stamp_future', 'stamp_near_future', 'effort_missing'), _joint_state),
    '/fault_observer/fault_estimate': (JointState, (
        'nan', 'inf', 'huge', 'short', 'empty', 'stamp_future', 'stamp_past'), _estimate),
    '/ftc_controller/commands': (Float64MultiArray, (
        'nan', 'inf', 'huge', 'empty', 'short', 'long'), lambda now, kind: _command(kind)),
    '/plant/origin': (TimeReference, ('future',), _origin),
}


#: --qos: the graph's writer QoS (liveliness lease included), or rclpy's default
QOS_CHOICES = {'lease': LIVE_WRITER_QOS, 'default': QoSProfile(depth=10)}


class Flooder(Node):
    """The flood's publishers. Its messages are serialized once per kind every REFRESH s (their
    stamps are then at most that old: 'now', 'past' and 'future' stay what they say), so that
    one process can keep 1 kHz."""

    REFRESH = 0.01  # [s]

    def __init__(self, topics: list[str], wrong_type_node: Node, qos: str = 'lease') -> None:
        super().__init__('flood')
        self.sent = {t: dict.fromkeys(FLOODS[t][1], 0) for t in topics}
        self.sent_wrong_type = dict.fromkeys(topics, 0)
        self.seconds = dict.fromkeys(topics, 0.0)
        self.started: dict[str, float] = {}  # ROS time [s] each topic's flood began
        writer = QOS_CHOICES[qos]
        self.qos = {t: JOIN_QOS if t == '/plant/origin' else writer for t in topics}
        self.pubs = {t: self.create_publisher(FLOODS[t][0], t, self.qos[t]) for t in topics}
        # another DDS participant: one may not have two types on a topic name
        self._strings = {t: wrong_type_node.create_publisher(String, t, 10) for t in topics}
        self._topics = topics
        self._refresh()
        from rclpy.serialization import serialize_message
        self._string = serialize_message(String(data='not the type of this topic'))

    def _refresh(self) -> None:
        from rclpy.serialization import serialize_message
        now = self.get_clock().now().nanoseconds
        self._wire = {t: {kind: serialize_message(FLOODS[t][2](now, kind))
                          for kind in FLOODS[t][1]} for t in self._topics}
        self._refreshed = time.monotonic()

    def flood(self, topics: list[str], rate: float, seconds: float) -> None:
        """Publish on `topics` at `rate` each for `seconds`, cycling through the kinds; every
        tenth tick also a String on each."""
        kinds = {t: cycle(FLOODS[t][1]) for t in topics}
        period, t0 = 1.0 / rate, time.monotonic()
        for topic in topics:
            self.started[topic] = self.get_clock().now().nanoseconds * 1e-9
        k = 0
        while time.monotonic() - t0 < seconds:
            wait = t0 + k * period - time.monotonic()
            if wait > 0.0:
                time.sleep(wait)
            if time.monotonic() - self._refreshed >= self.REFRESH:
                self._refresh()
            for topic in topics:
                kind = next(kinds[topic])
                self.pubs[topic].publish(self._wire[topic][kind])
                self.sent[topic][kind] += 1
                if k % 10 == 0:
                    self._strings[topic].publish(self._string)
                    self.sent_wrong_type[topic] += 1
            k += 1
        for topic in topics:
            self.seconds[topic] += time.monotonic() - t0


def _lease_ns(qos: QoSProfile) -> float:
    n = qos.liveliness_lease_duration.nanoseconds
    return math.inf if n <= 0 or n >= Infinite.nanoseconds else n  # 0: the default, none


def _compatible_readers(node: Node, topic: str, writer: QoSProfile) -> int:
    """The readers on `topic` the ROS graph shows that a writer of QoS `writer` matches: not
    those that ask for more reliability, durability or a shorter liveliness lease than it
    offers (rclpy's qos_check_compatible refuses every pair on the deadline Fast DDS reports
    for the graph's readers, so the three rules that matter here are checked directly)."""
    def matches(reader: QoSProfile) -> bool:
        return not ((reader.reliability == ReliabilityPolicy.RELIABLE
                     and writer.reliability == ReliabilityPolicy.BEST_EFFORT)
                    or (reader.durability == DurabilityPolicy.TRANSIENT_LOCAL
                        and writer.durability == DurabilityPolicy.VOLATILE)
                    or _lease_ns(writer) > _lease_ns(reader))
    return sum(matches(info.qos_profile) for info in node.get_subscriptions_info_by_topic(topic))


def _wait_for_readers(node: Flooder, wait: float) -> None:
    """Until every topic has a reader and each writer is matched with every reader the ROS graph
    shows on its topic that it can match, for MATCH_SETTLE on end (or `wait` has passed): a
    node may read a topic through several readers (a watcher beside the reader:
    ftc_common.liveliness) that are discovered one by one, and a message sent before a
    reliable reader matched never reaches it, so its node could not count it."""
    deadline = time.monotonic() + wait
    settled = Settled(lambda: all(0 < _compatible_readers(node, t, node.qos[t])
                                  <= p.get_subscription_count() for t, p in node.pubs.items()))
    while time.monotonic() < deadline and not settled():
        time.sleep(0.05)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-flood', description=__doc__.split('\n\n')[0])
    ap.add_argument('--rate', type=float, default=1000.0, help='messages per second per topic')
    ap.add_argument('--seconds', type=float, default=4.0,
                    help='flood length, per topic with --one-at-a-time')
    ap.add_argument('--topics', default=','.join(FLOODS),
                    help=f"comma-separated, of {', '.join(FLOODS)}")
    ap.add_argument('--one-at-a-time', action='store_true',
                    help='flood the topics in turn, --seconds each (default: all at once)')
    ap.add_argument('--qos', choices=sorted(QOS_CHOICES), default='lease',
                    help="the writers' QoS: the graph's own (lease), or rclpy's default")
    ap.add_argument('--wait', type=float, default=10.0,
                    help='seconds to wait for every topic to have a reader before flooding')
    args = ap.parse_args(argv)
    topics = [t for t in args.topics.split(',') if t]
    unknown = [t for t in topics if t not in FLOODS]
    if unknown or not args.rate > 0 or not args.seconds > 0:
        print(f'ftc-flood: unknown topics {unknown}' if unknown else
              'ftc-flood: --rate and --seconds must be > 0', file=sys.stderr)
        return 2
    from rclpy.context import Context
    rclpy.init()
    other = Context()
    rclpy.init(context=other)
    wrong_type_node = Node('flood_wrong_type', context=other)
    node = Flooder(topics, wrong_type_node, args.qos)
    try:
        _wait_for_readers(node, args.wait)
        for group in ([[t] for t in topics] if args.one_at_a_time else [topics]):
            node.flood(group, args.rate, args.seconds)
        for pub in node.pubs.values():
            pub.wait_for_all_acked()  # every reader has them before we count them sent
    except KeyboardInterrupt:
        pass
    finally:
        print(json.dumps({'sent': node.sent, 'wrong_type': node.sent_wrong_type,
                          'seconds': node.seconds, 'started': node.started}), flush=True)
        node.destroy_node()
        wrong_type_node.destroy_node()
        rclpy.try_shutdown()
        rclpy.try_shutdown(context=other)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
