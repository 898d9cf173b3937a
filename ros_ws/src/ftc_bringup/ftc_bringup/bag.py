"""rosbag2 bags with MCAP storage: writing what a recorder receives, and recovering a bag whose
writer was killed. ROS-free: serialized CDR bytes, int nanoseconds, rosbags types.

A bag is a directory with metadata.yaml (rosbag2 version 9) and one <dir>.mcap (profile ros2,
ros2msg schemas, cdr, each channel's offered QoS profiles in its metadata), the layout
`ros2 bag record -s mcap` writes, so ros2 bag, rosbags and Foxglove open it.

Durability: rosbags writes a chunk to the file when it holds 1 MiB; the recorder also closes
the chunk and flushes the file every `flush()` (once a second), so a SIGKILL loses at most
that much. What reached the disk is a valid MCAP prefix without a summary; `recover` reads it
record by record up to the first incomplete one and writes a complete bag from it.
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

BAG_VERSION = 9
INFINITE = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite duration


class BagError(RuntimeError):
    """A bag that cannot be written, read or recovered, with the reason in one line."""


def qos_time(ns: int) -> QosTime:
    if ns <= 0 or ns >= 2**31 * 1_000_000_000:
        return QosTime(0, 0) if ns <= 0 else INFINITE
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def make_qos(*, reliable: bool, transient_local: bool, depth: int, keep_all: bool = False,
             deadline_ns: int = 0, lifespan_ns: int = 0, liveliness: int = 1,
             lease_ns: int = 0) -> Qos:
    """A QoS profile as rosbag2 stores it (offered_qos_profiles)."""
    return Qos(QosHistory.KEEP_ALL if keep_all else QosHistory.KEEP_LAST, depth,
               QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if transient_local else QosDurability.VOLATILE,
               qos_time(deadline_ns), qos_time(lifespan_ns), QosLiveliness(liveliness),
               qos_time(lease_ns), False)


def typestore():
    return get_typestore(Stores.ROS2_JAZZY)


def ensure_type(store, msgtype: str, msgdef: str | None = None) -> bool:
    """True if `store` knows msgtype, registering it from a ros2msg definition if given."""
    if msgtype in store.fielddefs:
        return True
    if not msgdef:
        return False
    try:
        store.register(_types_from_schema(msgtype, msgdef))
    except Exception:  # noqa: BLE001 - a schema we cannot parse: the topic is skipped
        return False
    return msgtype in store.fielddefs


def _types_from_schema(msgtype: str, text: str) -> dict:
    """Types from a ros2msg schema: the type's own definition, then '=' * 80 separated
    'MSG: pkg/Name' sections for its dependencies."""
    types: dict = {}
    sections = text.split('=' * 80 + '\n')
    types.update(get_types_from_msg(sections[0], msgtype))
    for section in sections[1:]:
        head, _, body = section.partition('\n')
        if head.startswith('MSG: '):
            name = head[5:].strip()
            if '/msg/' not in name:
                name = name.replace('/', '/msg/', 1)
            types.update(get_types_from_msg(body, name))
    return types


@dataclass
class BagWriter:
    """Writes serialized messages into a new rosbag2 MCAP bag directory `path`."""

    path: Path
    store: object = field(default_factory=typestore)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=StoragePlugin.MCAP)
            self._writer.open()
        except Exception as exc:  # noqa: BLE001 - rosbags raises several types
            raise BagError(f'cannot create bag {self.path}: {exc}') from exc
        self._connections: dict[str, object] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    @property
    def topics(self) -> list[str]:
        return list(self._connections)

    def add_topic(self, topic: str, msgtype: str, offered_qos: list[Qos],
                  msgdef: str | None = None) -> None:
        if topic in self._connections:
            return
        if not ensure_type(self.store, msgtype, msgdef):
            raise BagError(f'no message definition for {msgtype} (topic {topic})')
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=self.store, offered_qos_profiles=offered_qos)
        self.counts[topic] = 0

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self._writer.write(self._connections[topic], log_time_ns, data)
        self.counts[topic] += 1

    def flush(self) -> None:
        """Put everything written so far on disk (a complete chunk), so a kill loses nothing
        older. Uses the storage object of the pinned rosbags (0.11)."""
        storage = self._writer.storage
        if storage.chunk.bio.tell():
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._writer.close()


@dataclass
class RecoverResult:
    path: Path
    messages: int
    per_topic: dict[str, int]
    damaged: Path | None
    truncated: bool


def recover(bag_dir: str | os.PathLike) -> RecoverResult:
    """Rebuild `bag_dir` from its .mcap after its writer died: every complete record up to the
    first incomplete one is kept. The damaged file is kept beside it as *.mcap.damaged. A bag
    that is already complete (metadata.yaml present and the file ends in a footer) is left."""
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader

    bag_dir = Path(bag_dir)
    files = sorted(bag_dir.glob('*.mcap'))
    if not bag_dir.is_dir() or not files:
        raise BagError(f'{bag_dir}: no .mcap file to recover')
    if len(files) > 1:
        raise BagError(f'{bag_dir}: {len(files)} .mcap files; recover handles one')
    src = files[0]
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[tuple[int, int, bytes]] = []
    truncated = False
    with open(src, 'rb') as f:
        try:
            for record in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, bytes(record.data)))
        except Exception as exc:  # noqa: BLE001 - McapError, EOFError, struct errors, ...
            # the first record the kill cut short; everything before it is good
            truncated = True
            last_error = exc
    if not truncated and (bag_dir / 'metadata.yaml').exists():
        return RecoverResult(bag_dir, len(messages), {}, None, False)
    if not channels and not messages and truncated:
        raise BagError(f'{src}: nothing readable ({type(last_error).__name__})')
    damaged = src.with_name(src.name + '.damaged')
    work = bag_dir.with_name(bag_dir.name + '.recovering')
    if work.exists():
        shutil.rmtree(work)
    writer = BagWriter(work)
    from rosbags.rosbag2.metadata import parse_qos
    topic_of: dict[int, str] = {}
    for cid, ch in sorted(channels.items()):
        schema = schemas.get(ch.schema_id)
        if schema is None:
            continue
        qos = parse_qos(ch.metadata.get('offered_qos_profiles', '[]'))
        writer.add_topic(ch.topic, schema.name, qos, schema.data.decode())
        topic_of[cid] = ch.topic
    for cid, log_time, data in sorted(messages, key=lambda m: m[1]):
        if cid in topic_of:
            writer.write(topic_of[cid], log_time, data)
    writer.close()
    (bag_dir / 'metadata.yaml').unlink(missing_ok=True)
    src.rename(damaged)
    for item in work.iterdir():
        target = bag_dir / (bag_dir.name + '.mcap' if item.suffix == '.mcap' else item.name)
        item.rename(target)
    _rewrite_relative_paths(bag_dir, f'{work.name}.mcap', f'{bag_dir.name}.mcap')
    work.rmdir()
    return RecoverResult(bag_dir, sum(writer.counts.values()), dict(writer.counts), damaged,
                         truncated)


def _rewrite_relative_paths(bag_dir: Path, old: str, new: str) -> None:
    meta = bag_dir / 'metadata.yaml'
    meta.write_text(meta.read_text().replace(old, new))
