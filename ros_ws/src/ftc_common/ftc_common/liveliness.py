"""What the middleware says about a subscription's writers: their liveliness (a dead peer,
within ftc_common.qos.LIVELINESS_LEASE) and samples it lost (DDS sample-lost events), counted
for /diagnostics. Attach with `PeerWatch(node, topic).callbacks` as a subscription's
`event_callbacks` (samples lost), and `watch(msg_type)` for the writers' liveliness: a reader
that requests no lease, as the control path's do so that writers with ROS's default QoS match
them, gets no liveliness event (ftc_common.qos)."""
from __future__ import annotations

from rclpy.event_handler import SubscriptionEventCallbacks

from .qos import WATCH_QOS
from .throttle import Throttled


def _ignore(_raw: bytes) -> None:
    pass


class PeerWatch:
    """alive: writers now alive; deaths: alive -> not-alive transitions seen; lost: samples
    the middleware reports lost; `on_change(alive)` is called on every liveliness change."""

    def __init__(self, node, topic: str, on_change=None) -> None:
        self._node, self.topic, self._on_change = node, topic, on_change
        self.alive = 0
        self.deaths = 0
        self.lost = 0
        self.unleased = 0  # writers that offer no lease: their death is the staleness rules'
        self._watcher = None
        self._warn_lost = Throttled(node.get_logger().warn)
        self.callbacks = SubscriptionEventCallbacks(liveliness=self._liveliness,
                                                    message_lost=self._message_lost)

    def watch(self, msg_type, callback_group=None) -> None:
        """Watch the liveliness of the topic's writers that offer a lease: a raw best-effort
        reader of depth 1 that requests it (WATCH_QOS) and drops what it takes unread, beside
        the node's own reader of the topic."""
        self._watcher = self._node.create_subscription(
            msg_type, self.topic, _ignore, WATCH_QOS, raw=True, callback_group=callback_group,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._liveliness,
                                                       incompatible_qos=self._unleased))

    def _unleased(self, info) -> None:
        # a writer offering no lease (ROS's default): heard by the node's reader, not here
        if info.total_count_change > 0 and self.unleased == 0:
            self._node.get_logger().info(
                f'{self.topic}: a writer offers no liveliness lease; its messages are taken, '
                'and its death is noticed by staleness only')
        self.unleased = info.total_count

    def _liveliness(self, info) -> None:
        was = self.alive
        self.alive = info.alive_count
        if info.not_alive_count_change > 0 and self.alive < was:
            self.deaths += info.not_alive_count_change
            self._node.get_logger().warn(
                f'{self.topic}: a writer stopped asserting liveliness (dead or hung); '
                f'{self.alive} alive')
        elif self.alive > was and self.deaths:
            self._node.get_logger().info(f'{self.topic}: a writer is alive again')
        if self._on_change is not None:
            self._on_change(self.alive)

    def _message_lost(self, info) -> None:
        self.lost = info.total_count
        self._warn_lost(f'{self.topic}: the middleware lost {info.total_count_change} '
                        f'sample(s) ({self.lost} so far)')

    @property
    def dead(self) -> bool:
        """A writer was alive and none is now."""
        return self.alive == 0 and self.deaths > 0

    def values(self, prefix: str) -> dict:
        return {f'{prefix}_writers_alive': self.alive, f'{prefix}_writer_deaths': self.deaths,
                f'{prefix}_samples_lost': self.lost,
                f'{prefix}_writers_unleased': self.unleased}
