"""ftc-bag: bag housekeeping without the ros2 CLI.

    ftc-bag info BAG        files, size, storage, duration, start/end, messages, and per topic
                            its type, count, serialization and QoS (like `ros2 bag info`);
                            verifies the MCAP CRCs
    ftc-bag recover BAG     rebuild a bag whose recorder was killed (SIGKILL, power loss) or
                            whose files are damaged, from every intact chunk

A bag that cannot be read is one line on stderr and exit status 1.
"""
from __future__ import annotations

import argparse
import os
import sys
from datetime import datetime, timezone

from ftc_analysis.bagdata import BagReadError, open_bag

from .bag import BagError, recover


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n} B' if unit == 'B' else f'{n:.1f} {unit}'
        n /= 1024
    return f'{n} B'


def _stamp(ns: int) -> str:
    """Seconds since the epoch (sim-time bags start near 0) and the UTC date, as ros2 bag info
    gives them."""
    date = datetime.fromtimestamp(ns // 10**9, tz=timezone.utc).strftime('%b %e %Y %H:%M:%S')
    return f'{date}.{ns % 10**9:09d} ({ns // 10**9}.{ns % 10**9:09d})'


def _qos(profiles) -> str:
    if not profiles:
        return 'qos ?'
    rel = {q.reliability.name.lower() for q in profiles}
    dur = {q.durability.name.lower() for q in profiles}
    return f"{'/'.join(sorted(rel))}, {'/'.join(sorted(dur))}"


def info_lines(path: str) -> list[str]:
    """What `ftc-bag info` prints; raises BagReadError."""
    with open_bag(path) as bag:
        files = [(c.path.name, c.size) for c in bag.checks]
        integrity = ('CRCs verified (data section and summary)' if bag.crc_verified else
                     'none: the writer left the MCAP CRCs 0 (payloads unverified)')
        meta = bag.info
        lines = [
            f'Bag:               {path}',
            f"Files:             {', '.join(name for name, _ in files) or '-'}",
            f'Bag size:          {_size(sum(size for _, size in files))}',
            f"Storage id:        {meta.get('storage_identifier', '?')} (rosbag2 version "
            f"{meta.get('version', '?')}, ros_distro {bag.ros_distro or '?'})",
            f'Integrity:         {integrity}',
            f'Duration:          {bag.duration // 10**9}.{bag.duration % 10**9:09d} s',
        ]
        if bag.message_count:
            lines += [f'Start:             {_stamp(bag.start_time)}',
                      f'End:               {_stamp(bag.end_time - 1)}']
        else:
            lines += ['Start:             -', 'End:               -']
        lines += [f'Messages:          {bag.message_count}',
                  f'Topics:            {len(bag.connections)}']
        for c in sorted(bag.connections, key=lambda c: c.topic):
            lines.append(f'  {c.topic:40s} {c.msgtype:36s} {c.msgcount:8d}  '
                         f'{c.ext.serialization_format}, {_qos(c.ext.offered_qos_profiles)}')
    return lines


def cmd_info(path: str) -> int:
    try:
        lines = info_lines(path)
    except BagReadError as exc:
        print(f'ftc-bag: {exc}', file=sys.stderr)
        return 1
    print('\n'.join(lines))
    return 0


def cmd_recover(path: str) -> int:
    try:
        r = recover(path)
    except (BagError, BagReadError) as exc:
        print(f'ftc-bag: {exc}', file=sys.stderr)
        return 1
    if r.damaged is None:
        print(f'{path}: complete already ({r.messages} messages); nothing to do')
        return 0
    notes = []
    if r.truncated:
        notes.append('no footer: the writer did not close the file')
    if r.damaged_chunks:
        notes.append(f'{r.damaged_chunks} damaged chunks skipped')
    if r.lost:
        notes.append(f'{r.lost} messages without a readable channel dropped')
    of = f' of {r.expected}' if r.expected is not None else ''
    kept = ', '.join(p.name for p in (r.damaged, r.damaged_metadata) if p is not None)
    print(f'{path}: recovered {r.messages}{of} messages on {len(r.per_topic)} topics'
          f"{' (' + '; '.join(notes) + ')' if notes else ''}; the old files are kept as "
          f'{kept}')
    for topic, n in sorted(r.per_topic.items()):
        print(f'  {topic:40s} {n:8d}')
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-bag', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    for name in ('info', 'recover'):
        sub.add_parser(name).add_argument('bag')
    args = ap.parse_args(argv)
    try:
        return cmd_info(args.bag) if args.cmd == 'info' else cmd_recover(args.bag)
    except BrokenPipeError:  # `ftc-bag info BAG | head`: the reader went away
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


if __name__ == '__main__':
    raise SystemExit(main())
