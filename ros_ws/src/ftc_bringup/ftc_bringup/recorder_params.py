"""The recorder's parameters, once (ftc_common.paramspec)."""
from __future__ import annotations

from ftc_common.paramspec import Param, Spec


def _check_topic_types(entries) -> str | None:
    for e in entries:
        if e and (e.count('=') != 1 or not all(e.split('='))):
            return f"topic_types entries are 'TOPIC=TYPE', got {e!r}"
    return None


SPEC = Spec('recorder', (
    Param('topics', [''], "topics to record; [''] or empty = every topic in the graph (except "
          '/rosout, /parameter_events)'),
    Param('topic_types', [''], "expected types, 'TOPIC=pkg/msg/Type' each: such a topic is "
          'recorded with that type only (a publisher of another type is not recorded, and '
          'logged); other topics take the one type the graph shows', check=_check_topic_types),
    Param('output', '', "bag directory to create; '' = rosbag2_YYYY_MM_DD-HH_MM_SS in the "
          'working directory'),
    Param('qos_depth', 1000, 'history depth of best-effort subscriptions (reliable ones keep '
          'all); reliability and durability follow what every publisher offers', '', 1,
          1_000_000),
    Param('discovery_period', 0.2, 'graph polling period', 's', 0.01, 60.0),
    Param('flush_period', 1.0, 'how often the bag is put on disk', 's', 0.05, 3600.0),
    Param('lockstep_join', False, "join the plant's lockstep (ftc_common.lockstep) once every "
          'topic of `topics` is subscribed, so that the run starts with the bag listening'),
    Param('clock_topic', '',
          "log time = the header stamp of the newest message recorded on this topic (e.g. "
          "'/joint_states' in lockstep: the plant's time, without reading /clock); '' = the "
          "node's clock at receipt (sim time under use_sim_time)"),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
))
