"""live_view: the running graph in Foxglove, as foxglove_bridge shows a ROS 2 system.

A Foxglove WebSocket server (foxglove-sdk; protocol foxglove.websocket.v1) that offers the
graph's topics as channels with their ros2msg schemas (the text the recorder writes into its
MCAP files) and forwards each message as the raw CDR it arrived in: nothing is deserialized.
A topic is subscribed in ROS only while some client subscribes to its channel, best-effort, so
that without clients the graph carries no extra reader and a slow client can never hold a
writer back (lockstep runs stay what they are). A topic with a rate limit (`max_rate`,
`topic_max_rates`) is not taken message by message: its reader keeps only the newest sample
(KEEP_LAST 1, on a node that is never spun, as rclpy's wait_for_message does) and a timer
takes it at that rate, so the cost follows the rate forwarded, not the rate published; a topic
without a limit (0) is forwarded whole from a callback. With `sim_time`, /clock is the server's
time (taken the same way): Foxglove's timeline follows the plant. With `robot`, it also offers
the arm's URDF on /robot_description and its links' transforms on /live_view/arm_tf
(tf2_msgs/TFMessage, from the forward kinematics of each forwarded JointState, and the
desired pose under ghost/: ftc_bringup.live.ArmView), for the layout's 3D panel. Parameters
in ftc_bringup.live_view_params.

    ros2 run ftc_bringup live_view --ros-args -p port:=8765
    then Foxglove: Open connection > Foxglove WebSocket > ws://localhost:8765
"""
from __future__ import annotations

import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from ftc_common import cdr
from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.lockstep import JOIN_QOS
from ftc_common.msgtypes import import_message_type
from ftc_common.params import declare_spec
from ftc_common.spin import run_node
from ftc_common.stamps import stamp_to_ns
from ftc_common.throttle import Throttled

from .bag import ros2msg_schema, typestore
from .live import ARM_TF, DESCRIPTION, ArmView, RateLimit, load_robot, offered, parse_topic_rates
from .live_view_params import SPEC

TIME_RATE = 30.0  # [Hz] of server-time broadcasts: a timeline needs no more
DESCRIPTION_PERIOD = 2.0  # [s] between repeats of the URDF to the clients that asked for it


class _Listener:
    """The server's callbacks (its own thread): the clients subscribed to each topic, applied
    by the node's timer in the executor's thread (rclpy entities are made there only).

    Kept as sets of client ids, not counts: the SDK calls on_unsubscribe when a client
    unsubscribes *or* disconnects, so one client leaving can report more unsubscriptions than
    it made, and a count would then drop a topic that another client still watches."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.subscribers: dict[str, set[int]] = {}
        self.changed = False

    def on_subscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribers.setdefault(channel.topic, set()).add(client.id)
            self.changed = True

    def on_unsubscribe(self, client, channel) -> None:
        with self.lock:
            self.subscribers.get(channel.topic, set()).discard(client.id)
            self.changed = True


class LiveViewNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('live_view', **kwargs)
        import foxglove
        from foxglove.websocket import Capability
        p = declare_spec(self, SPEC)
        self._wanted = [t for t in p['topics'] if t]
        self._rate, self._rates = p['max_rate'], parse_topic_rates(p['topic_max_rates'])
        self._sim_time = p['sim_time']
        self._qos = QoSProfile(depth=p['qos_depth'], history=HistoryPolicy.KEEP_LAST,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
        self._newest_qos = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                                      reliability=ReliabilityPolicy.BEST_EFFORT)
        # the polled readers' node: no executor ever sees it, the timer takes from its readers
        self._poll_node = Node('live_view_poll', context=self.context,
                               start_parameter_services=False, enable_rosout=False)
        self._store = typestore()
        self._listener = _Listener()
        self._fox = foxglove.Context()  # (not _context: the rclpy Node has one)
        try:
            self.server = foxglove.start_server(
                name='ftc live view', host=p['host'], port=p['port'],
                capabilities=[Capability.Time] if self._sim_time else [],
                server_listener=self._listener, context=self._fox,
                message_backlog_size=p['message_backlog'])
        except Exception as exc:  # noqa: BLE001 - e.g. the port is taken: a one-line reason
            raise ValueError(f"cannot serve on {p['host']}:{p['port']}: {exc}") from exc
        self._foxglove = foxglove
        self.channels: dict[str, object] = {}   # topic -> foxglove.Channel
        self._types: dict[str, str] = {}
        self.limits: dict[str, RateLimit] = {}
        self._subs: dict[str, object] = {}     # topic -> its reader (polled or not)
        self._polled: dict[str, object] = {}   # the rate-limited ones
        self.skipped: dict[str, str] = {}
        self._clock_sub = None
        self._sim_ns = 0
        self._time_limit = RateLimit(TIME_RATE)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['discovery_period'], self._discover, clock=wall)
        self.create_timer(0.05, self._apply_subscriptions, clock=wall)
        # twice the highest limit: a topic is taken at most at its rate, and about at it
        fastest = max([TIME_RATE, self._rate, *self._rates.values()])
        self.create_timer(0.5 / fastest, self._poll, clock=wall)
        self._arm_setup(p)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'])
        self._discover()
        self.get_logger().info(
            f"Foxglove WebSocket server on ws://{p['host']}:{self.server.port} "
            f"({', '.join(self._wanted) if self._wanted else 'every topic'}; at most "
            f"{self._rate:g} Hz each{', sim time from /clock' if self._sim_time else ''})")

    # -- the arm in 3D -----------------------------------------------------------------------
    def _arm_setup(self, p) -> None:
        self._arm = None
        self._arm_channels: dict[str, object] = {}
        self._arm_js = self._arm_origin = None
        self._origin_ns = None  # the plant's time origin [ns], once /plant/origin is heard
        self._description_due = 0.0
        if not p['robot']:
            return
        from manip_model import SinusoidalTrajectory
        arm = load_robot(p['robot'], p['robot_link_lengths'], p['robot_joint_names'])
        desired = None
        if p['robot_ghost'] and arm.n == 2:
            traj = SinusoidalTrajectory(tuple(p['trajectory_amplitude']),
                                        tuple(p['trajectory_omega']))
            desired = lambda t: traj.sample(t)[0]  # noqa: E731
        self._arm = ArmView(arm, self._store, desired)
        self._warn_arm = Throttled(self.get_logger().error)
        self._arm_topic = p['robot_joint_states']
        for topic, msgtype in ((ARM_TF, 'tf2_msgs/msg/TFMessage'),
                               (DESCRIPTION, 'std_msgs/msg/String')):
            self._arm_channels[topic] = self._foxglove.Channel(
                topic, message_encoding='cdr', context=self._fox,
                schema=self._foxglove.Schema(
                    name=msgtype, encoding='ros2msg',
                    data=ros2msg_schema(self._store, msgtype).encode()))
        self.limits[ARM_TF] = RateLimit(self._rates.get(ARM_TF, self._rate))

    def _arm_subscriptions(self, wanted: set) -> None:
        from sensor_msgs.msg import JointState, TimeReference
        if (ARM_TF in wanted) != (self._arm_js is not None):
            if self._arm_js is None:
                self._arm_js = self._poll_node.create_subscription(
                    JointState, self._arm_topic, lambda data: None, self._newest_qos,
                    raw=True)
                self._arm_origin = self._poll_node.create_subscription(
                    TimeReference, '/plant/origin', lambda msg: None, JOIN_QOS)
            else:
                self._poll_node.destroy_subscription(self._arm_js)
                self._poll_node.destroy_subscription(self._arm_origin)
                self._arm_js = self._arm_origin = None
        if DESCRIPTION in wanted:
            self._description_due = 0.0  # a new client: send it now
        else:
            self._description_due = float('inf')

    def _arm_poll(self, now: float, log_time: int) -> None:
        if now >= self._description_due:
            self._description_due = now + DESCRIPTION_PERIOD
            self._arm_channels[DESCRIPTION].log(self._arm.description, log_time=log_time)
        if self._arm_js is None or now < self.limits[ARM_TF].next_allowed:
            return
        origin = _take(self._arm_origin)
        if origin is not None:
            self._origin_ns = stamp_to_ns(origin.time_ref)  # None until then: no ghost
        data = _take(self._arm_js)
        if data is None:
            return
        try:
            fields = cdr.joint_state(data)
        except cdr.CdrError:
            self._arm.bad += 1
            return
        q = self._arm.positions(fields.name, fields.position)
        if q is not None and self.limits[ARM_TF].allow(now):
            self._arm_channels[ARM_TF].log(
                self._arm.tf_message(fields.stamp_ns, q, self._origin_ns), log_time=log_time)

    # -- channels -------------------------------------------------------------------------
    def _discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic in self.skipped or topic in \
                    self._arm_channels or not offered(topic, self._wanted):
                continue
            if len(types) != 1:
                continue  # several types on one name: wait (a stray publisher may go away)
            try:
                schema = ros2msg_schema(self._store, types[0])
                import_message_type(types[0])
            except Exception as exc:  # noqa: BLE001 - a type we cannot describe: not offered
                self.skipped[topic] = f'{types[0]}: {exc}'
                self.get_logger().warn(f'not offering {topic}: {self.skipped[topic]}')
                continue
            self.channels[topic] = self._foxglove.Channel(
                topic, message_encoding='cdr', context=self._fox,
                schema=self._foxglove.Schema(name=types[0], encoding='ros2msg',
                                             data=schema.encode()))
            self.limits[topic] = RateLimit(self._rates.get(topic, self._rate))
            self._types[topic] = types[0]

    def _apply_subscriptions(self) -> None:
        with self._listener.lock:
            if not self._listener.changed:
                return
            self._listener.changed = False
            wanted = {t for t, ids in self._listener.subscribers.items() if ids}
        if self._arm is not None:
            try:
                self._arm_subscriptions(wanted)
            except Exception as exc:  # noqa: BLE001 - e.g. a bad topic name: said, not fatal
                self._arm.bad += 1
                self._warn_arm(f'arm view: {type(exc).__name__}: {exc}')
        for topic in wanted - set(self._subs):
            if topic not in self.channels:
                continue
            msg_type = import_message_type(self._types[topic])
            if self.limits[topic].period > 0.0:
                self._subs[topic] = self._polled[topic] = self._poll_node.create_subscription(
                    msg_type, topic, lambda data: None, self._newest_qos, raw=True)
            else:
                self._subs[topic] = self.create_subscription(
                    msg_type, topic, lambda data, t=topic: self._forward(t, data), self._qos,
                    raw=True)
        for topic in set(self._subs) - wanted:
            sub = self._subs.pop(topic)
            if self._polled.pop(topic, None) is not None:
                self._poll_node.destroy_subscription(sub)
            else:
                self.destroy_subscription(sub)
        active = bool(self._subs) or self._arm_js is not None
        if self._sim_time and active != (self._clock_sub is not None):
            if active:
                self._clock_sub = self._poll_node.create_subscription(
                    ClockMsg, '/clock', lambda msg: None, self._newest_qos)
            else:
                self._poll_node.destroy_subscription(self._clock_sub)
                self._clock_sub = None

    # -- data path ------------------------------------------------------------------------
    def _forward(self, topic: str, data: bytes) -> None:
        self.limits[topic].allow(time.monotonic())  # counts it (no limit on this path)
        self.channels[topic].log(data, log_time=self._sim_ns if self._sim_time
                                 else time.time_ns())

    def _poll(self) -> None:
        now = time.monotonic()
        taken = []
        for topic, sub in self._polled.items():
            if now >= self.limits[topic].next_allowed:
                got = _take(sub)
                if got is not None and self.limits[topic].allow(now):
                    taken.append((topic, got))
        if self._clock_sub is not None:
            # after the messages: the newest /clock is then at least each one's publication
            clock = _take(self._clock_sub)
            if clock is not None:
                self._sim_ns = stamp_to_ns(clock.clock)
                if self._time_limit.allow(now):
                    self.server.broadcast_time(self._sim_ns)
        log_time = self._sim_ns if self._sim_time else time.time_ns()
        for topic, data in taken:
            self.channels[topic].log(data, log_time=log_time)
        if self._arm is not None:
            try:
                self._arm_poll(now, log_time)
            except Exception as exc:  # noqa: BLE001 - the arm's drawing never stops the rest
                self._arm.bad += 1
                self._warn_arm(f'arm view: {type(exc).__name__}: {exc}')

    # -- reporting ------------------------------------------------------------------------
    def _diagnostics(self):
        forwarded = {f'forwarded {t}': lim.passed for t, lim in self.limits.items()}
        if self._arm is not None:
            forwarded['arm joint states not shown'] = self._arm.bad
        yield status('ftc_bringup: live_view', WARN if self.skipped else OK,
                     f'{len(self.channels)} channels, {len(self._subs)} subscribed by clients',
                     {'port': self.server.port, 'channels': len(self.channels),
                      'subscribed': sorted(self._subs), 'not_offered': self.skipped,
                      **forwarded}, hardware_id='live_view')

    def close(self) -> None:
        self.server.stop()
        self._poll_node.destroy_node()


def _take(sub):
    """The newest message a never-spun reader holds, or None."""
    with sub.handle:
        got = sub.handle.take_message(sub.msg_type, sub.raw)
    return None if got is None else got[0]


def main(args=None) -> int:
    return run_node(LiveViewNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
