"""The test client's subscriptions: one per advertised channel asked for, and again when the
server answers 'Unknown channel ID' for a channel it advertised (the Foxglove SDK's server can
advertise a channel before its connection knows it), a bounded number of times."""
from __future__ import annotations

import json

from ftc_bringup import foxglove_client
from ftc_bringup.foxglove_client import RESUBSCRIBE, FoxgloveClient


class _Ws:
    def __init__(self) -> None:
        self.sent: list[dict] = []

    def send(self, text: str) -> None:
        self.sent.append(json.loads(text))


def _advertise(*channels):
    return {'op': 'advertise', 'channels': [{'id': cid, 'topic': topic}
                                            for cid, topic in channels]}


def test_an_unknown_channel_answer_is_subscribed_again_up_to_the_bound(monkeypatch):
    monkeypatch.setattr(foxglove_client, 'RESUBSCRIBE_AFTER', 0.0)
    c, ws = FoxgloveClient('ws://unused', topics=('/a',)), _Ws()
    c._on_json(ws, _advertise((3, '/a'), (4, '/b')))
    assert ws.sent == [{'op': 'subscribe', 'subscriptions': [{'id': 1, 'channelId': 3}]}]
    unknown = {'op': 'status', 'level': 2, 'message': 'Unknown channel ID: 3'}
    c._on_json(ws, unknown)
    assert ws.sent[-1] == {'op': 'subscribe', 'subscriptions': [{'id': 2, 'channelId': 3}]}
    c._on_json(ws, {'op': 'status', 'level': 2, 'message': 'Unknown channel ID: 9'})
    c._on_json(ws, {'op': 'status', 'level': 0, 'message': 'something else'})
    assert len(ws.sent) == 2  # not advertised to us, or not about a channel: nothing
    for _ in range(2 * RESUBSCRIBE):
        c._on_json(ws, unknown)
    assert len(ws.sent) == 1 + RESUBSCRIBE and c.resubscribed == {3: RESUBSCRIBE}
    assert {s['channelId'] for m in ws.sent for s in m['subscriptions']} == {3}
