"""The plant's status file is written by a thread of its own: a write held up by the disk
holds up nothing else, statuses handed over meanwhile are superseded by the newest, and close()
leaves the last one on disk."""
from __future__ import annotations

import json
import os
import threading

from manip_plant.status_file import StatusFile


def test_a_held_write_blocks_no_put_and_the_newest_wins(tmp_path, monkeypatch):
    path = str(tmp_path / 'status.json')
    release, entered = threading.Event(), threading.Event()
    replace = os.replace

    def held_replace(src, dst):  # the first rename waits, as on a busy journal
        entered.set()
        release.wait(10.0)
        replace(src, dst)
    monkeypatch.setattr(os, 'replace', held_replace)
    f = StatusFile(path)
    f.put({'plant_time_s': 1.0})
    assert entered.wait(10.0)
    for t in (2.0, 3.0, 4.0):  # returns while the write is held: the caller goes on
        f.put({'plant_time_s': t})
    assert not os.path.exists(path) and f.writes == 0
    monkeypatch.setattr(os, 'replace', replace)
    release.set()
    f.close()
    assert json.loads(open(path).read()) == {'plant_time_s': 4.0}
    assert f.writes == 2 and f.error is None  # 1.0, then the newest; 2.0 and 3.0 superseded
    assert not os.path.exists(path + '.tmp')


def test_a_failed_write_is_kept_and_the_next_one_clears_it(tmp_path):
    d = tmp_path / 'not_yet'
    f = StatusFile(str(d / 'status.json'))
    f.put({'state': 'running'})
    f.close()  # the thread has ended: its error stays
    assert isinstance(f.error, OSError) and f.writes == 0
    d.mkdir()
    f = StatusFile(str(d / 'status.json'))
    f.put({'state': 'running'})
    f.put({'state': 'completed'})
    f.close()
    assert f.error is None and json.loads((d / 'status.json').read_text())['state'] == 'completed'
