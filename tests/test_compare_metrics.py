"""scripts/compare_metrics.py on metrics files made here: the machine's fields ignored, a
changed tracking figure found, and --merged taking topics one topic now carries only when
their counts agree."""
from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / 'scripts'))
import compare_metrics  # noqa: E402

MERGE = '/est=/fault,/residual'


def _metrics(messages: dict, wall: float = 1.0, rms: float = 0.1) -> dict:
    run = {'name': 'a', 'run': {'status': 'completed', 'wall_time_s': wall, 'bags': [f'r{wall}']},
           'loop': {'ticks': 10, 'tick_rate_hz_wall': 1 / wall}, 'tracking': {'rms': [rms]},
           'messages': {'/diagnostics': int(wall), **messages}, 'relay_delay': {'p50': wall}}
    return {'runs': [run], 'table1_ratio_pd_comp_over_pdsmc': [1.0]}


def _compare(tmp_path, before: dict, after: dict, *args: str) -> int:
    paths = []
    for name, m in (('before', before), ('after', after)):
        paths.append(tmp_path / f'{name}.json')
        paths[-1].write_text(json.dumps(m))
    return compare_metrics.main([str(p) for p in paths] + list(args))


def test_only_what_the_run_determines_is_compared(tmp_path, capsys):
    before = _metrics({'/js': 5})
    assert _compare(tmp_path, before, _metrics({'/js': 5}, wall=3.0)) == 0
    assert _compare(tmp_path, before, _metrics({'/js': 5}, rms=0.2)) == 1
    assert 'tracking.rms.0: 0.1 -> 0.2' in capsys.readouterr().out


def test_merged_topics_count_as_the_one_that_carries_them(tmp_path):
    before = _metrics({'/js': 5, '/fault': 5, '/residual': 5})
    after = _metrics({'/js': 5, '/est': 5})
    assert _compare(tmp_path, before, after) == 1  # without --merged: other topics
    assert _compare(tmp_path, before, after, '--merged', MERGE) == 0
    short = copy.deepcopy(before)
    short['runs'][0]['messages']['/residual'] = 4
    assert _compare(tmp_path, short, after, '--merged', MERGE) == 1
    assert _compare(tmp_path, before, _metrics({'/js': 5, '/est': 6}), '--merged', MERGE) == 1
