"""A minimal Foxglove WebSocket client, for the live view's tests and benchmark and for a look
at a running live view from a shell:

    python -m ftc_bringup.foxglove_client [ws://localhost:8765] [--topics T,...] [--seconds 10]

prints, per subscribed topic, the messages received and their rate. It speaks the protocol
itself (JSON control messages, binary data frames) over `websockets`; decoding the CDR
payloads is left to the caller (with the advertised schema).

The Foxglove SDK's server speaks the foxglove.websocket.v1 protocol under its current name,
foxglove.sdk.v1, only (every foxglove-sdk release, and foxglove_bridge >= 3); a client offers
both names, as the Foxglove app does.
"""
from __future__ import annotations

import argparse
import json
import re
import struct
import sys
import threading
import time

SUBPROTOCOLS = ('foxglove.sdk.v1', 'foxglove.websocket.v1')
RESUBSCRIBE, RESUBSCRIBE_AFTER = 20, 0.1  # times, [s]
MESSAGE_DATA, TIME = 0x01, 0x02  # binary opcodes, server to client


class FoxgloveClient(threading.Thread):
    """Subscribes to `topics` (None: every channel) as they are advertised and records what
    arrives, (channel id, log time [ns], payload), until the server closes, `seconds` have
    passed, or `drop_after` messages came, when it drops the connection without unsubscribing
    (a client that vanishes)."""

    def __init__(self, url: str, topics=None, drop_after: int | None = None,
                 seconds: float | None = None, connect_timeout: float = 60.0) -> None:
        super().__init__(daemon=True)
        self.url, self.topics, self.drop_after = url, topics, drop_after
        self.seconds, self.connect_timeout = seconds, connect_timeout
        self.subprotocol = None
        self.channels: dict[int, dict] = {}     # id -> the advertised channel
        self.subscribed: dict[int, int] = {}    # subscription id -> channel id
        self.resubscribed: dict[int, int] = {}  # channel id -> subscriptions sent again
        self.messages: list[tuple[int, int, bytes]] = []
        self.times: list[int] = []              # the server's time broadcasts [ns]
        self.first_wall = self.last_wall = None
        self.error = None

    def run(self) -> None:
        from websockets.sync.client import connect
        deadline = time.monotonic() + self.connect_timeout
        while True:
            try:
                ws = connect(self.url, subprotocols=list(SUBPROTOCOLS), max_size=None,
                             open_timeout=2.0)
                break
            except OSError as exc:  # not up yet
                if time.monotonic() > deadline:
                    self.error = f'no server at {self.url}: {exc}'
                    return
                time.sleep(0.2)
        self.subprotocol = ws.subprotocol
        with ws:
            self._receive(ws)

    def _receive(self, ws) -> None:
        from websockets.exceptions import ConnectionClosed
        end = None if self.seconds is None else time.monotonic() + self.seconds
        try:
            while end is None or time.monotonic() < end:
                try:
                    frame = ws.recv(timeout=1.0 if end else 60.0)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    self._on_json(ws, json.loads(frame))
                elif frame[0] == MESSAGE_DATA:
                    sub, log_time = struct.unpack_from('<IQ', frame, 1)
                    self.messages.append((self.subscribed[sub], log_time, frame[13:]))
                    self.last_wall = time.monotonic()
                    self.first_wall = self.first_wall or self.last_wall
                    if self.drop_after and len(self.messages) >= self.drop_after:
                        ws.socket.close()  # gone without a goodbye
                        return
                elif frame[0] == TIME:
                    self.times.append(struct.unpack_from('<Q', frame, 1)[0])
        except ConnectionClosed:
            pass  # the server stopped (the run ended)
        except Exception as exc:  # noqa: BLE001 - reported to the caller
            self.error = repr(exc)

    def _on_json(self, ws, msg: dict) -> None:
        if msg.get('op') == 'status':
            self._on_status(ws, msg)
            return
        if msg.get('op') != 'advertise':
            return
        new = []
        for ch in msg['channels']:
            self.channels[ch['id']] = ch
            if self.topics is None or ch['topic'] in self.topics:
                new.append(ch['id'])
        self._subscribe(ws, new)

    def _subscribe(self, ws, channel_ids: list[int]) -> None:
        new = []
        for cid in channel_ids:
            sub = len(self.subscribed) + 1
            self.subscribed[sub] = cid
            new.append({'id': sub, 'channelId': cid})
        if new:
            ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))

    def _on_status(self, ws, msg: dict) -> None:
        """The Foxglove SDK's server sends an advertisement before the connection's own
        channel map holds the channel: a subscription sent at once can come back as 'Unknown
        channel ID: N' (seen under load: nothing arrived). Such a channel, advertised to us, is
        subscribed again a moment later, up to RESUBSCRIBE times."""
        match = re.search(r'Unknown channel ID: (\d+)', str(msg.get('message', '')))
        if match is None:
            return
        cid = int(match.group(1))
        if cid in self.channels and self.resubscribed.get(cid, 0) < RESUBSCRIBE:
            self.resubscribed[cid] = self.resubscribed.get(cid, 0) + 1
            time.sleep(RESUBSCRIBE_AFTER)
            self._subscribe(ws, [cid])

    def counts(self) -> dict[str, int]:
        """Messages received per topic."""
        out: dict[str, int] = {}
        for cid, _, _ in self.messages:
            topic = self.channels[cid]['topic']
            out[topic] = out.get(topic, 0) + 1
        return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='foxglove_client', description=__doc__.split('\n\n')[0])
    ap.add_argument('url', nargs='?', default='ws://localhost:8765')
    ap.add_argument('--topics', help='comma-separated (default: every channel)')
    ap.add_argument('--seconds', type=float, default=10.0)
    args = ap.parse_args(argv)
    c = FoxgloveClient(args.url, args.topics.split(',') if args.topics else None,
                       seconds=args.seconds, connect_timeout=5.0)
    c.start()
    c.join()
    if c.error:
        print(f'foxglove_client: {c.error}', file=sys.stderr)
        return 1
    print(f'{c.url} ({c.subprotocol}): {len(c.channels)} channels')
    for topic, n in sorted(c.counts().items()):
        print(f'  {topic}: {n} messages, {n / args.seconds:.1f} /s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
