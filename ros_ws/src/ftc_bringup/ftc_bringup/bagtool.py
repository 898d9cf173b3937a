"""ftc-bag: bag housekeeping without the ros2 CLI.

    ftc-bag info BAG        topics, types, counts, duration (like `ros2 bag info`)
    ftc-bag recover BAG     rebuild a bag whose recorder was killed (SIGKILL, power loss)
"""
from __future__ import annotations

import argparse
import sys

from .bag import BagError, recover


def cmd_info(path: str) -> int:
    from rosbags.rosbag2 import Reader
    try:
        with Reader(path) as reader:
            print(f'bag:       {path}')
            print(f'storage:   {reader.metadata["storage_identifier"]}, version '
                  f'{reader.metadata["version"]}')
            print(f'duration:  {reader.duration * 1e-9:.3f} s')
            print(f'messages:  {reader.message_count}')
            for c in reader.connections:
                qos = c.ext.offered_qos_profiles
                rel = qos[0].reliability.name.lower() if qos else '?'
                print(f'  {c.topic:40s} {c.msgtype:36s} {c.msgcount:8d}  {rel}')
    except Exception as exc:  # noqa: BLE001 - one line for any unreadable bag
        print(f'ftc-bag: cannot read {path}: {exc}', file=sys.stderr)
        return 1
    return 0


def cmd_recover(path: str) -> int:
    try:
        r = recover(path)
    except BagError as exc:
        print(f'ftc-bag: {exc}', file=sys.stderr)
        return 1
    if r.damaged is None:
        print(f'{path}: complete already ({r.messages} messages); nothing to do')
        return 0
    print(f'{path}: recovered {r.messages} messages on {len(r.per_topic)} topics'
          f"{' (the file ended mid-record)' if r.truncated else ''}; the damaged file is "
          f'{r.damaged}')
    for topic, n in sorted(r.per_topic.items()):
        print(f'  {topic:40s} {n:8d}')
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-bag', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='cmd', required=True)
    for name in ('info', 'recover'):
        sub.add_parser(name).add_argument('bag')
    args = ap.parse_args(argv)
    return cmd_info(args.bag) if args.cmd == 'info' else cmd_recover(args.bag)


if __name__ == '__main__':
    raise SystemExit(main())
