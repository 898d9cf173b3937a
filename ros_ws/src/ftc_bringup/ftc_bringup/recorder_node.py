"""recorder: writes topics to a rosbag2 bag with MCAP storage, like `ros2 bag record -s mcap`.

Raw subscriptions (nothing is deserialized); log time = the node's clock at receipt (sim time
under use_sim_time), or with `clock_topic` the header stamp of the newest message on that
topic (the plant's samples carry its time, so a lockstep recorder reads no /clock); header
stamps stay inside the messages. Topics are subscribed as they
appear in the graph, with the reliability and durability all their publishers offer (as
rosbag2 adapts), and the offered profiles are stored in the bag. SIGINT / SIGTERM close the
bag with its metadata; after a SIGKILL, `ftc-bag recover BAG` rebuilds it from the disk.
"""
from __future__ import annotations

import os
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

from ftc_common import cdr, lockstep
from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.liveliness import PeerWatch
from ftc_common.msgtypes import import_message_type
from ftc_common.params import declare_spec

from .bag import BagError, BagWriter, make_qos
from .recorder_params import SPEC

# graph plumbing a bag should not hold unless asked by name
SKIPPED_BY_DEFAULT = ('/rosout', '/parameter_events')


def offered_qos(info) -> object:
    """rclpy TopicEndpointInfo -> the rosbags Qos rosbag2 stores for it."""
    q = info.qos_profile
    return make_qos(reliable=q.reliability == ReliabilityPolicy.RELIABLE,
                    transient_local=q.durability == DurabilityPolicy.TRANSIENT_LOCAL,
                    depth=q.depth, keep_all=q.history == HistoryPolicy.KEEP_ALL,
                    deadline_ns=q.deadline.nanoseconds, lifespan_ns=q.lifespan.nanoseconds,
                    liveliness=int(q.liveliness), lease_ns=q.liveliness_lease_duration.nanoseconds)


class RecorderNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('recorder', **kwargs)
        p = declare_spec(self, SPEC)
        self._topics = [t for t in p['topics'] if t]
        output, self._depth = p['output'], p['qos_depth']
        period, flush, diag = p['discovery_period'], p['flush_period'], p['diagnostics_period']
        if not output:
            output = time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
        try:
            self.bag = BagWriter(os.path.abspath(output))
        except BagError as exc:
            raise ValueError(str(exc)) from exc
        self._types = dict(e.split('=') for e in p['topic_types'] if e)
        self._clock_topic, self._log_ns = p['clock_topic'], 0
        self._subs = {}
        self._watches: dict[str, PeerWatch] = {}
        self.skipped: dict[str, str] = {}
        self._wrong_type: set[str] = set()
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(period, self._discover, clock=self._wall)
        self.create_timer(flush, self.bag.flush, clock=self._wall)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, diag)
        self._discover()
        if p['lockstep_join']:
            if not self._topics:
                raise ValueError('lockstep_join needs the list of topics to wait for')
            lockstep.Participant(self, lambda: all(t in self._subs for t in self._topics))
        self.get_logger().info(f'recording to {self.bag.path} '
                               f"({', '.join(self._topics) if self._topics else 'all topics'})")

    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self.skipped:
                continue
            if self._topics and topic not in self._topics:
                continue
            if not self._topics and topic in SKIPPED_BY_DEFAULT:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            expected = self._types.get(topic)
            if expected is not None:
                # never the first type that shows up: the one the graph has there
                others = sorted({i.topic_type for i in infos} - {expected})
                if others and topic not in self._wrong_type:
                    self._wrong_type.add(topic)
                    self.get_logger().warn(f'{topic}: publishers of {others} ignored; '
                                           f'recording {expected} only')
                infos = [i for i in infos if i.topic_type == expected]
                types = [expected]
            if not infos:
                continue  # only subscribers so far: wait for a publisher's QoS
            if len(types) != 1:
                self.skipped[topic] = f'{len(types)} types on one topic'
                self.get_logger().warn(f'not recording {topic}: {self.skipped[topic]}')
                continue
            try:
                msg_class = import_message_type(types[0])
                self.bag.add_topic(topic, types[0], [offered_qos(i) for i in infos])
            except (ValueError, BagError) as exc:
                self.skipped[topic] = str(exc)
                self.get_logger().warn(f'not recording {topic}: {exc}')
                continue
            q = [i.qos_profile for i in infos]
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in q)
            # reliable topics KEEP_ALL: a stalled recorder holds its writers back (their
            # histories, ftc_common.qos.OUTPUT_DEPTH) instead of losing samples
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_ALL if reliable else HistoryPolicy.KEEP_LAST,
                depth=self._depth,
                reliability=(ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT),
                durability=(DurabilityPolicy.TRANSIENT_LOCAL
                            if all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in q)
                            else DurabilityPolicy.VOLATILE))
            self._watches[topic] = watch = PeerWatch(self, topic)
            self._subs[topic] = self.create_subscription(
                msg_class, topic, lambda data, t=topic: self._on_message(t, data), qos,
                raw=True, event_callbacks=watch.callbacks)
            self.get_logger().info(f'recording {topic} [{types[0]}]')

    def _on_message(self, topic: str, data: bytes) -> None:
        if self.bag.closed:
            return
        if not self._clock_topic:
            self.bag.write(topic, self.get_clock().now().nanoseconds, data)
            return
        if topic == self._clock_topic:
            try:
                sec, nanosec = cdr.header_stamp(data)
                self._log_ns = max(self._log_ns, sec * 1_000_000_000 + nanosec)
            except cdr.CdrError:
                pass  # recorded as it came; the time stays where it was
        self.bag.write(topic, self._log_ns, data)

    def _diagnostics(self):
        lost = sum(w.lost for w in self._watches.values())
        yield status('ftc_bringup: recorder', WARN if self.skipped or lost else OK,
                     f'{len(self._subs)} topics' + (f', {len(self.skipped)} skipped'
                                                    if self.skipped else '')
                     + (f', {lost} samples lost by the middleware' if lost else ''),
                     {'bag': str(self.bag.path), 'messages': sum(self.bag.counts.values()),
                      'samples_lost': lost, 'wrong_type_topics': sorted(self._wrong_type),
                      **{f'count {k}': v for k, v in self.bag.counts.items()}},
                     hardware_id='recorder')

    def close(self) -> None:
        """Close the bag with its metadata (called by run_node on any normal shutdown)."""
        if not self.bag.closed:
            self.bag.close()
            n = sum(self.bag.counts.values())
            # the logger may be gone after rclpy shut down: print
            print(f'[recorder] bag {self.bag.path} closed: {n} messages on '
                  f'{len(self.bag.counts)} topics', flush=True)


def main(args=None) -> int:
    """Like run_node, but SIGINT / SIGTERM first drain what the middleware already holds
    (rclpy's own handlers would shut the context down with messages still queued)."""
    import signal
    import sys

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from ftc_common.spin import drain, make_executor, release

    stop = []
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    node = executor = None
    try:
        try:
            node = RecorderNode()
        except ValueError as exc:
            print(f'error: {exc}', file=sys.stderr)
            return 2
        executor = make_executor()
        executor.add_node(node)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.1)
        # drain what the middleware already holds: until 0.3 s of silence, but at most 3 s
        # (topics that stay live would otherwise keep a stopped recorder running)
        drain(executor, lambda: sum(node.bag.counts.values()), 0.3, 3.0)
    finally:
        if node is not None:
            node.close()
        release(executor, node)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
