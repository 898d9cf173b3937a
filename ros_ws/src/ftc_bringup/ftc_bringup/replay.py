"""ftc-replay: publish a bag's messages on their topics with their recorded timing, like
`ros2 bag play`.

    ftc-replay BAG [--rate R] [--topics T ...] [--start-offset S] [--loop] [--clock [HZ]]
                   [--wait-for-subscribers N] [--delay S] [--wait-for-all-acked MS]
    ftc-replay RUN/bag --diagnose [--set NAME=VALUE ...] [--params FILE] [--rate R] [--out DIR]

--diagnose: the run's delayed samples through a fresh fault_observer, its estimates recorded
to a new bag and compared (ftc_bringup.diagnose).

Timing follows the log times (receive times) scaled by 1/rate, on the steady clock, with one
timer re-armed to the next message (no sleep loop). Publishers use the QoS the bag recorded
as offered (reliability, durability; history depth at least 1000). --clock publishes
rosgraph_msgs/Clock with the bag time at HZ (default 100) for nodes with use_sim_time.
--wait-for-all-acked MS (as `ros2 bag play` has) waits, whenever a publisher has half its
history unacknowledged and at the end, until every matched reliable subscriber acknowledged
what it was sent, or MS milliseconds: the replay then never outruns its own history. (Fast DDS
acknowledges on heartbeats, so waiting after every message would cap the rate near one message
per heartbeat.) Waits that time out are counted and printed. A subscriber's own history is the
subscriber's business: the analysis paths use KEEP_ALL (ftc_common.qos).

The bag is opened with ftc_analysis.bagdata.open_bag, which verifies it (MCAP CRCs, metadata)
before anything is published: a corrupt or unreadable bag is one line on stderr and exit
status 1, also when the damage is only found while replaying.
"""
from __future__ import annotations

import argparse
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg

from ftc_analysis.bagdata import BagReadError, BagReader, open_bag
from ftc_common.msgtypes import import_message_type
from ftc_common.qos import LIVE_WRITER_QOS
from ftc_common.stamps import ns_to_stamp


class MissingTopics(ValueError):
    """--topics named topics the bag does not have."""


def open_replay_bag(path: str, topics=None) -> tuple[BagReader, list]:
    """The verified bag and the connections to replay (all, or those on `topics`). Raises
    BagReadError for a bag that cannot be read, MissingTopics for unknown topics."""
    reader = open_bag(path)
    connections = [c for c in reader.connections if not topics or c.topic in topics]
    missing = set(topics or ()) - {c.topic for c in connections}
    if missing:
        reader.close()
        raise MissingTopics(', '.join(sorted(missing)))
    return reader, connections


def replay_messages(reader: BagReader, connections, offset_ns: int = 0):
    """(connection, log time ns, raw CDR) from `offset_ns` after the bag's first message, in
    log time order; BagReadError if the bag turns out damaged on the way."""
    return reader.messages(connections=connections, start=reader.start_time + offset_ns)


def _publisher_qos(conn) -> QoSProfile:
    from rosbags.interfaces import QosDurability, QosReliability
    offered = conn.ext.offered_qos_profiles
    reliable = not offered or all(q.reliability == QosReliability.RELIABLE for q in offered)
    latched = bool(offered) and all(q.durability == QosDurability.TRANSIENT_LOCAL
                                    for q in offered)
    depth = max([1000] + [q.depth for q in offered])
    # the graph's liveliness lease offered too: readers that request one (ftc_common.qos)
    # match a replay as they match the live node
    return QoSProfile(depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE,
                      liveliness=LIVE_WRITER_QOS.liveliness,
                      liveliness_lease_duration=LIVE_WRITER_QOS.liveliness_lease_duration)


class ReplayNode(Node):
    def __init__(self, reader, connections, args) -> None:
        super().__init__('replay')
        self._reader = reader
        self._connections = connections
        self._rate = args.rate
        self._loop = args.loop
        self._offset_ns = int(args.start_offset * 1e9)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        qos = {c.id: _publisher_qos(c) for c in connections}
        self._pubs = {c.id: self.create_publisher(import_message_type(c.msgtype), c.topic,
                                                  qos[c.id]) for c in connections}
        self._ack_every = {i: max(1, q.depth // 2) for i, q in qos.items()}
        self._unacked = dict.fromkeys(qos, 0)
        self._clock_pub = None
        if args.clock is not None:
            self._clock_pub = self.create_publisher(ClockMsg, '/clock', 10)
            self.create_timer(1.0 / args.clock, self._publish_clock, clock=self._wall)
        self.published = 0
        self.finished = Future()
        self._bag_now_ns = None
        self._wait_for = args.wait_for_subscribers
        self._delay = args.delay
        self._ack_timeout = (None if args.wait_for_all_acked is None
                             else Duration(nanoseconds=int(args.wait_for_all_acked * 1e6)))
        self.ack_timeouts = 0
        self._timer = self.create_timer(0.05, self._start, clock=self._wall)
        self._created = time.monotonic()

    def matched(self, subscribers: int = 1) -> bool:
        """Every topic's publisher has at least `subscribers` matched subscriptions."""
        return all(p.get_subscription_count() >= subscribers for p in self._pubs.values())

    def _start(self) -> None:
        if not self.matched(self._wait_for):
            return
        if time.monotonic() - self._created < self._delay:
            return
        self._timer.cancel()
        self._begin_pass()

    def _begin_pass(self) -> None:
        self._it = replay_messages(self._reader, self._connections, self._offset_ns)
        self._bag_t0 = self._reader.start_time + self._offset_ns
        self._wall_t0 = time.monotonic()
        self._next = next(self._it, None)
        self._schedule()

    def _due_wall(self, log_ns: int) -> float:
        return self._wall_t0 + (log_ns - self._bag_t0) * 1e-9 / self._rate

    def _schedule(self) -> None:
        if self._next is None:
            if self._loop:
                self._begin_pass()
                return
            self.finished.set_result(True)
            return
        delay = max(self._due_wall(self._next[1]) - time.monotonic(), 1e-6)
        self._timer = self.create_timer(delay, self._on_due, clock=self._wall)

    def _on_due(self) -> None:
        self._timer.cancel()
        self.destroy_timer(self._timer)
        now = time.monotonic()
        while self._next is not None and self._due_wall(self._next[1]) <= now:
            conn, log_ns, data = self._next
            self._pubs[conn.id].publish(data)  # raw CDR: publish() takes serialized bytes
            if self._ack_timeout is not None:
                self._unacked[conn.id] += 1
                if self._unacked[conn.id] >= self._ack_every[conn.id]:
                    self._wait_acked(conn.id)
            self._bag_now_ns = log_ns
            self.published += 1
            self._next = next(self._it, None)
        self._schedule()

    def _wait_acked(self, conn_id: int) -> None:
        if not self._pubs[conn_id].wait_for_all_acked(self._ack_timeout):
            self.ack_timeouts += 1
        self._unacked[conn_id] = 0

    def wait_all_acked(self) -> None:
        """At the end: every publisher's samples acknowledged (or the timeout counted)."""
        if self._ack_timeout is not None:
            for conn_id in self._pubs:
                self._wait_acked(conn_id)

    def _publish_clock(self) -> None:
        if self._clock_pub is not None and self._bag_now_ns is not None:
            self._clock_pub.publish(ClockMsg(clock=ns_to_stamp(self._bag_now_ns)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-replay', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag')
    ap.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    ap.add_argument('--topics', nargs='+', help='only these topics')
    ap.add_argument('--start-offset', type=float, default=0.0,
                    help='skip this much of the bag [s]')
    ap.add_argument('--loop', action='store_true', help='start again at the end')
    ap.add_argument('--clock', type=float, nargs='?', const=100.0,
                    help='publish /clock from the bag time at this rate [Hz] (default 100)')
    ap.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                    help='start once every topic has N matched subscribers')
    ap.add_argument('--delay', type=float, default=0.0, help='wall seconds before starting')
    ap.add_argument('--wait-for-all-acked', type=float, metavar='MS',
                    help='after each message, wait up to MS milliseconds until every '
                         'reliable subscriber acknowledged it')
    diag = ap.add_argument_group('fault analysis (--diagnose)')
    diag.add_argument('--diagnose', action='store_true',
                      help="replay the run's /joint_states_delayed into a fresh fault_observer "
                           'and compare its estimates (ftc_bringup.diagnose)')
    diag.add_argument('--set', action='append', metavar='NAME=VALUE',
                      help='a fault_observer parameter for the fresh observer (repeatable)')
    diag.add_argument('--params', metavar='FILE',
                      help='the observer parameters (default: RUN/params/fault_observer.yaml)')
    diag.add_argument('--out', metavar='DIR', help='where the new bag and the report go '
                                                   '(default: RUN/diagnosis)')
    args, ros_args = ap.parse_known_args(argv)
    if not args.rate > 0:
        print('ftc-replay: --rate must be > 0', file=sys.stderr)
        return 2
    if args.wait_for_all_acked is not None and not args.wait_for_all_acked > 0:
        print('ftc-replay: --wait-for-all-acked must be > 0 [ms]', file=sys.stderr)
        return 2
    if args.diagnose:
        from .diagnose import DiagnoseError, run
        try:
            return run(args)
        except DiagnoseError as exc:
            print(f'ftc-replay: {exc}', file=sys.stderr)
            return exc.status
    if args.set or args.params or args.out:
        print('ftc-replay: --set, --params and --out go with --diagnose', file=sys.stderr)
        return 2
    try:
        reader, connections = open_replay_bag(args.bag, args.topics)
    except BagReadError as exc:
        print(f'ftc-replay: cannot read {exc}', file=sys.stderr)
        return 1
    except MissingTopics as exc:
        print(f'ftc-replay: not in the bag: {exc}', file=sys.stderr)
        return 2
    rclpy.init(args=ros_args)
    node = None
    status = 0
    try:
        node = ReplayNode(reader, connections, args)
        print(f'ftc-replay: {args.bag}: {len(connections)} topics at x{args.rate:g}',
              flush=True)
        while rclpy.ok() and not node.finished.done():
            rclpy.spin_once(node, timeout_sec=0.1)
        node.wait_all_acked()
        # reliable publishers: give late acknowledgements a moment before tearing down
        end = time.monotonic() + 0.5
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        acks = (f', {node.ack_timeouts} not acknowledged in time'
                if args.wait_for_all_acked is not None else '')
        print(f'ftc-replay: published {node.published} messages{acks}', flush=True)
    except BagReadError as exc:  # damage found while replaying (a bag without CRCs)
        print(f'ftc-replay: stopped: {exc}', file=sys.stderr)
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        reader.close()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    raise SystemExit(main())
