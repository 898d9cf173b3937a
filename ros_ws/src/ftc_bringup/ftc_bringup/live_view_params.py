"""The live view's parameters, once (ftc_common.paramspec)."""
from __future__ import annotations

from ftc_common.paramspec import Param, Spec

from .live import parse_topic_rates


def _check_rates(entries) -> str | None:
    try:
        parse_topic_rates(entries)
    except ValueError as exc:
        return str(exc)
    return None


SPEC = Spec('live_view', (
    Param('host', '127.0.0.1', 'address the Foxglove WebSocket server binds to (0.0.0.0: every '
          'interface)'),
    Param('port', 8765, "the server's TCP port (Foxglove's default; 0 = any free port, "
          'logged)', '', 0, 65535),
    Param('topics', [''], "topics offered to clients; [''] or empty = every topic in the graph "
          '(except /rosout, /parameter_events)'),
    Param('max_rate', 50.0, 'most messages forwarded per second of wall time on each topic '
          '(the newest at each period; 0 = every message)', 'Hz', 0.0, 1e6),
    Param('topic_max_rates', [''], "per-topic overrides of max_rate, 'TOPIC=HZ' each",
          check=_check_rates),
    Param('sim_time', False, "forward /clock as the server's time (Foxglove's timeline then "
          'follows the plant) and stamp forwarded messages with it instead of the wall clock'),
    Param('qos_depth', 100, 'history depth of the best-effort subscriptions of topics without '
          'a rate limit', '', 1, 100_000),
    Param('message_backlog', 1024, 'messages buffered per client; a slow client loses the '
          'oldest, never holds up the graph', '', 16, 1_000_000),
    Param('discovery_period', 0.5, 'graph polling period (new topics are offered to clients)',
          's', 0.01, 60.0),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
))
