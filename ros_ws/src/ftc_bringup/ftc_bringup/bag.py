"""rosbag2 bags with MCAP storage: writing what a recorder receives, and recovering a bag whose
writer was killed or whose file was damaged. ROS-free: serialized CDR bytes, int nanoseconds,
rosbags types.

A bag is a directory with metadata.yaml (rosbag2 version 9) and one <dir>.mcap (profile ros2,
ros2msg schemas, cdr, each channel's offered QoS profiles in its metadata), the layout
`ros2 bag record -s mcap` writes, so ros2 bag, rosbags and Foxglove open it. Unlike rosbags'
own writer (which leaves every CRC 0), BagWriter puts the MCAP CRCs in: each chunk's, the data
section's (Data End record) and the summary's (footer), so readers detect corrupt bytes
(ftc_analysis.bagdata.open_bag checks them all).

Durability: rosbags writes a chunk to the file when it holds 1 MiB; the recorder also closes
the chunk and flushes the file every `flush()` (once a second), so a SIGKILL loses at most
that much. What reached the disk is a valid MCAP prefix without a summary. `recover` salvages
every chunk that is intact (its CRC matches, where it has one): it reads the file record by
record (the killed writer's case: up to the first incomplete record), resynchronises on the
next intact chunk after damaged bytes, and also follows the summary's chunk index when the
footer survived (damaged opening records); then it writes a complete bag from what it found.
"""
from __future__ import annotations

import mmap
import os
import shutil
import struct
import zlib
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ftc_analysis.bagdata import MCAP_MAGIC, BagReadError, one_line, open_bag

BAG_VERSION = 9
INFINITE = QosTime(2147483647, 4294967295)  # how rosbag2 writes an infinite duration


class BagError(RuntimeError):
    """A bag that cannot be written, read or recovered, with the reason in one line."""

    def __init__(self, message: object) -> None:
        super().__init__(one_line(message))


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


def ros2msg_schema(store, msgtype: str) -> str:
    """The ros2msg schema text of `msgtype`: what rosbags' writer puts in the MCAP schema
    record of the recorder's bags (the live view advertises the same)."""
    return store.generate_msgdef(msgtype, ros_version=2)[0]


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


_CHUNK_CRC_AT = 1 + 8 + 8 + 8 + 8   # opcode, length, start, end, uncompressed size


def _crc_range(f, start: int, end: int, crc: int) -> int:
    f.seek(start)
    while start < end:
        block = f.read(min(1 << 20, end - start))
        if not block:
            raise BagError(f'{getattr(f, "name", "bag")}: shorter than written')
        crc = zlib.crc32(block, crc)
        start += len(block)
    return crc


class _CrcMcapWriter(McapWriter):
    """rosbags 0.11's MCAP writer with the CRCs it leaves 0: every chunk's (patched into the
    chunk record once written), the data section's in Data End and the summary's in the
    footer (both patched at close). The data section CRC runs along chunk by chunk."""

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        self._readback = self.path.open('rb')
        self._data_crc = 0
        self._data_crc_end = 0

    def close_chunk(self) -> None:
        with self.chunk.bio.getbuffer() as raw:
            crc = zlib.crc32(raw)
        start = self.bio.tell()
        super().close_chunk()
        end = self.bio.tell()
        self.bio.seek(start + _CHUNK_CRC_AT)
        self.bio.write(struct.pack('<I', crc))
        self.bio.seek(end)
        self.bio.flush()
        self._data_crc = _crc_range(self._readback, self._data_crc_end, end, self._data_crc)
        self._data_crc_end = end

    def close(self, version: int, metadata: str) -> None:
        super().close(version, metadata)
        self._readback.close()
        with self.path.open('r+b') as f:
            size = f.seek(0, 2)
            footer_at = size - 8 - 29
            f.seek(footer_at)
            footer = f.read(29)
            opcode, _, summary_start, _, _ = struct.unpack('<BQQQI', footer)
            data_end = (summary_start or footer_at) - 13
            f.seek(data_end)
            if opcode != 0x02 or f.read(1) != b'\x0f':
                raise BagError(f'{self.path}: unexpected MCAP layout from rosbags; no CRCs')
            crc = _crc_range(f, self._data_crc_end, data_end, self._data_crc)
            f.seek(data_end + 9)
            f.write(struct.pack('<I', crc))
            summary_crc = zlib.crc32(footer[:25], _crc_range(f, summary_start or footer_at,
                                                              footer_at, 0))
            f.seek(footer_at + 25)
            f.write(struct.pack('<I', summary_crc))
            f.flush()
            os.fsync(f.fileno())

    def abort(self) -> None:
        self._readback.close()
        super().abort()


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _CrcMcapWriter}


@dataclass
class BagWriter:
    """Writes serialized messages into a new rosbag2 MCAP bag directory `path`."""

    path: Path
    store: object = field(default_factory=typestore)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        try:
            self._writer = _Writer(self.path, version=BAG_VERSION,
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
        """Put everything written so far on disk (a complete chunk with its CRC), so a kill
        loses nothing older. Uses the storage object of the pinned rosbags (0.11)."""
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
    damaged: Path | None          # the original file, kept beside the rebuilt one
    truncated: bool               # the file ends without a footer (its writer was killed)
    damaged_chunks: int = 0       # chunks skipped: CRC mismatch or unparsable
    expected: int | None = None   # messages the (intact) summary counts, if there was one
    lost: int = 0                 # messages found but dropped (no schema or channel for them)
    damaged_metadata: Path | None = None  # the old metadata.yaml, if there was one


# MCAP opcodes (https://mcap.dev/spec)
_HEADER, _FOOTER, _SCHEMA, _CHANNEL, _MESSAGE, _CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
_CHUNK_INDEX, _STATISTICS, _DATA_END = 0x08, 0x0B, 0x0F
_OPCODES = range(0x01, 0x11)
_COMPRESSIONS = (b'', b'lz4', b'zstd')


class _Damaged(Exception):
    pass


def _fields(data, pos: int, fmt: str, limit: int) -> tuple:
    end = pos + struct.calcsize(fmt)
    if end > limit:
        raise _Damaged('record past its end')
    return struct.unpack_from(fmt, data, pos)


def _parse(cls, body: bytes, length: int | None = None, *, exact: bool = True):
    """One record body (without opcode and length) with the mcap library's reader, which
    must use all of it if `exact` (later MCAP versions may append fields to index records)."""
    from mcap.data_stream import ReadDataStream
    stream = ReadDataStream(BytesIO(body))
    try:
        record = cls.read(stream) if length is None else cls.read(stream, length)
    except Exception as exc:  # noqa: BLE001 - EndOfFile, UnicodeDecodeError, struct.error
        raise _Damaged(f'{cls.__name__}: {exc}') from exc
    if exact and stream.count != len(body):
        raise _Damaged(f'{cls.__name__} shorter than its record')
    return record


class _Scan:
    """What an MCAP file still holds: the records of every intact chunk (by file offset), the
    schemas and channels outside chunks, and the summary's chunk offsets and statistics."""

    def __init__(self, data) -> None:
        self.data = data
        self.size = len(data)
        self.chunks: dict[int, tuple[bool, list]] = {}  # offset -> (CRC checked, records)
        self.bad_chunks: set[int] = set()
        self.loose: list = []          # schemas, channels, messages outside chunks (data)
        self.summary: list = []        # schemas and channels of the summary section
        self.summary_trusted = False   # its CRC matched
        self.chunk_offsets: list[int] = []
        self.expected: int | None = None
        self.footer = False            # a footer was found (by either pass)

    # --- chunks
    def chunk_records(self, pos: int, limit: int) -> tuple[bool, list]:
        """Parse the chunk record at `pos` (bounded by `limit`); its CRC, if non-zero, must
        match. Returns (CRC checked, records inside)."""
        from mcap.records import Channel, Message, Schema
        from rosbags.rosbag2.storage_mcap import decompress
        data = self.data
        body = pos + 9
        _, _, usize, crc, clen = _fields(data, body, '<QQQII', limit)
        comp = bytes(data[body + 32:body + 32 + clen])
        if comp not in _COMPRESSIONS:
            raise _Damaged('unknown compression')
        (csize,) = _fields(data, body + 32 + clen, '<Q', limit)
        start = body + 40 + clen
        if start + csize > limit or usize > 1 << 32:
            raise _Damaged('chunk past its end')
        try:
            raw = decompress(bytes(data[start:start + csize]), comp.decode(), usize, crc)
        except Exception as exc:  # noqa: BLE001 - ReaderError (size, CRC), codec errors
            raise _Damaged(str(exc)) from exc
        records, at = [], 0
        while at < len(raw):
            opcode, length = _fields(raw, at, '<BQ', len(raw))
            rec = raw[at + 9:at + 9 + length]
            if len(rec) != length:
                raise _Damaged('record past the chunk end')
            if opcode == _SCHEMA:
                records.append(_parse(Schema, rec))
            elif opcode == _CHANNEL:
                records.append(_parse(Channel, rec))
            elif opcode == _MESSAGE:
                if length < 22:
                    raise _Damaged('short message record')
                records.append(_parse(Message, rec, length))
            at += 9 + length
        return bool(crc), records

    def add_chunk(self, pos: int, limit: int, *, count_bad: bool = True) -> bool:
        if pos in self.chunks:
            return True
        try:
            self.chunks[pos] = self.chunk_records(pos, limit)
        except _Damaged:
            if count_bad:
                self.bad_chunks.add(pos)
            return False
        self.bad_chunks.discard(pos)
        return True

    def crc_chunk_at(self, pos: int) -> bool:
        """A chunk record whose every length agrees and whose CRC is non-zero and matches
        starts at `pos`: where reading can go on after damaged bytes."""
        data, size = self.data, self.size
        if pos + 9 + 40 > size or data[pos] != _CHUNK:
            return False
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        if length < 40 or pos + 9 + length > size:
            return False
        usize, crc, clen = struct.unpack_from('<QII', data, pos + 9 + 16)
        if crc == 0 or clen > 4 or pos + 9 + 40 + clen > size:
            return False
        (csize,) = struct.unpack_from('<Q', data, pos + 9 + 32 + clen)
        if 40 + clen + csize != length or (clen == 0 and csize != usize):
            return False
        try:
            checked, records = self.chunk_records(pos, pos + 9 + length)
        except _Damaged:
            return False
        self.chunks[pos] = (checked, records)
        return True

    def resync(self, pos: int) -> int | None:
        """Offset of the next intact CRC-checked chunk at or after `pos`, if any."""
        while True:
            pos = self.data.find(bytes([_CHUNK]), pos)
            if pos < 0:
                return None
            if self.crc_chunk_at(pos):
                return pos
            pos += 1

    # --- the two passes
    def stream(self) -> None:
        """Record by record from the start: the only way into a file without a summary. After
        damaged bytes it goes on at the next intact CRC-checked chunk, if any."""
        from mcap.records import Channel, Message, Schema
        data, size = self.data, self.size
        pos, in_summary = 8, False
        while pos + 9 <= size:
            opcode, length = struct.unpack_from('<BQ', data, pos)
            end = pos + 9 + length
            ok = opcode in _OPCODES and end <= size
            if ok:
                try:
                    if opcode == _CHUNK:
                        ok = self.add_chunk(pos, end)
                    elif opcode in (_SCHEMA, _CHANNEL):
                        rec = _parse(Schema if opcode == _SCHEMA else Channel,
                                     bytes(data[pos + 9:end]))
                        (self.summary if in_summary else self.loose).append(rec)
                    elif opcode == _MESSAGE and not in_summary and length >= 22:
                        self.loose.append(_parse(Message, bytes(data[pos + 9:end]), length))
                    elif opcode == _DATA_END:
                        in_summary = True
                    elif opcode == _FOOTER:
                        self.footer = True
                        return
                except _Damaged:
                    ok = False
            if ok:
                pos = end
                continue
            nxt = self.resync(pos + 1)
            if nxt is None:
                return
            pos = nxt

    def index(self) -> None:
        """Through the footer and the summary's chunk index: reaches chunks after damaged
        opening records. Chunk offsets from a summary whose CRC fails are still tried (each
        chunk's own CRC decides); its schemas, channels and statistics are not used."""
        from mcap.records import Channel, ChunkIndex, Schema, Statistics
        data, size = self.data, self.size
        footer_at = size - 8 - 29
        if footer_at < 8 or bytes(data[size - 8:]) != MCAP_MAGIC:
            return
        opcode, length, start, _, crc = struct.unpack_from('<BQQQI', data, footer_at)
        if opcode != _FOOTER or length != 20:
            return
        self.footer = True
        if not 8 <= start <= footer_at:  # 0: no summary
            return
        self.summary_trusted = bool(crc) and crc == zlib.crc32(
            data[footer_at:footer_at + 25], zlib.crc32(data[start:footer_at]))
        pos, records = start, []
        while pos + 9 <= footer_at:
            opcode, length = struct.unpack_from('<BQ', data, pos)
            end = pos + 9 + length
            if end > footer_at:
                break
            body = bytes(data[pos + 9:end])
            try:
                if opcode in (_SCHEMA, _CHANNEL):
                    records.append(_parse(Schema if opcode == _SCHEMA else Channel, body))
                elif opcode == _CHUNK_INDEX:
                    records.append(_parse(ChunkIndex, body, exact=False))
                elif opcode == _STATISTICS:
                    records.append(_parse(Statistics, body, exact=False))
            except _Damaged:
                break
            pos = end
        for rec in records:
            if isinstance(rec, ChunkIndex):
                self.chunk_offsets.append(rec.chunk_start_offset)
            elif isinstance(rec, Statistics):
                if self.summary_trusted:
                    self.expected = rec.message_count
            elif self.summary_trusted or not crc:
                self.summary.append(rec)
        for offset in self.chunk_offsets:
            if 8 <= offset < size:
                self.add_chunk(offset, size, count_bad=self.summary_trusted or not crc)

    # --- the result
    def salvage(self) -> tuple[dict, dict, list, int]:
        """(schemas, channels, messages in file order, damaged chunks). Where any CRC was
        found the file has them all, and only CRC-checked records are taken."""
        from mcap.records import Channel, Message, Schema
        crcs = self.summary_trusted or any(checked for checked, _ in self.chunks.values())
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        messages: list[Message] = []
        damaged = len(self.bad_chunks)
        sources = []
        for offset in sorted(self.chunks):
            checked, records = self.chunks[offset]
            if crcs and not checked:
                damaged += 1
                continue
            sources.append(records)
        if not crcs:
            sources.append(self.loose)
        # schemas and channels: chunks first, then the summary (which repeats them)
        for records in [*sources, self.summary if (self.summary_trusted or not crcs) else []]:
            for rec in records:
                if isinstance(rec, Schema):
                    schemas.setdefault(rec.id, rec)
                elif isinstance(rec, Channel):
                    channels.setdefault(rec.id, rec)
        for records in sources:
            messages.extend(r for r in records if isinstance(r, Message))
        return schemas, channels, messages, damaged


def _intact(bag_dir: Path) -> int | None:
    """The message count if the bag reads completely and verifies, else None."""
    try:
        with open_bag(bag_dir) as bag:
            return sum(1 for _ in bag.messages())
    except BagReadError:
        return None


def _free_name(path: Path) -> Path:
    if not path.exists():
        return path
    k = 1
    while path.with_name(f'{path.name}.{k}').exists():
        k += 1
    return path.with_name(f'{path.name}.{k}')


def recover(bag_dir: str | os.PathLike) -> RecoverResult:
    """Rebuild `bag_dir` from its .mcap after its writer died or its files were damaged: every
    intact chunk is kept (see the module docstring), and a new metadata.yaml and .mcap are
    written from them. The damaged file is kept beside it as *.mcap.damaged (and a damaged
    metadata.yaml as metadata.yaml.damaged). A bag that reads completely and verifies is left
    alone (`damaged` None)."""
    from rosbags.rosbag2.metadata import parse_qos

    bag_dir = Path(bag_dir).absolute()
    files = sorted(bag_dir.glob('*.mcap')) if bag_dir.is_dir() else []
    if not files:
        raise BagError(f'{bag_dir}: no .mcap file to recover')
    if len(files) > 1:
        raise BagError(f'{bag_dir}: {len(files)} .mcap files; recover handles one')
    src = files[0]
    if (bag_dir / 'metadata.yaml').exists() and (n := _intact(bag_dir)) is not None:
        return RecoverResult(bag_dir, n, {}, None, False)
    try:
        with open(src, 'rb') as f:
            if os.fstat(f.fileno()).st_size == 0:
                raise BagError(f'{src}: empty file; nothing to recover')
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
                scan = _Scan(data)
                scan.stream()
                scan.index()
                schemas, channels, messages, damaged_chunks = scan.salvage()
                messages = [(m.channel_id, m.log_time, bytes(m.data)) for m in messages]
    except OSError as exc:
        raise BagError(f'{src}: cannot read: {exc.strerror or exc}') from exc
    if not channels and not messages:
        raise BagError(f'{src}: nothing readable (no intact chunk or channel)')
    damaged = _free_name(src.with_name(src.name + '.damaged'))
    work = bag_dir.parent / f'.{bag_dir.name}.recovering'
    try:
        if work.exists():
            shutil.rmtree(work)
        work.mkdir()
        writer = BagWriter(work / bag_dir.name)
        topic_of: dict[int, str] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            if schema is None:
                continue
            try:
                qos = parse_qos(ch.metadata.get('offered_qos_profiles', '[]'))
            except Exception:  # noqa: BLE001 - a QoS text rosbags cannot parse: none kept
                qos = []
            try:
                writer.add_topic(ch.topic, schema.name, qos,
                                 schema.data.decode(errors='replace'))
            except BagError:
                continue
            topic_of[cid] = ch.topic
        lost = 0
        for cid, log_time, raw in sorted(messages, key=lambda m: m[1]):
            if cid in topic_of:
                writer.write(topic_of[cid], log_time, raw)
            else:
                lost += 1
        writer.close()
        meta, old_meta = bag_dir / 'metadata.yaml', None
        if meta.exists():
            old_meta = _free_name(bag_dir / 'metadata.yaml.damaged')
            meta.rename(old_meta)
        src.rename(damaged)
        for item in (work / bag_dir.name).iterdir():
            item.rename(bag_dir / item.name)
        shutil.rmtree(work)
    except OSError as exc:
        raise BagError(f'{bag_dir}: cannot write the recovered bag: {exc}') from exc
    return RecoverResult(bag_dir, sum(writer.counts.values()), dict(writer.counts), damaged,
                         not scan.footer, damaged_chunks, scan.expected, lost, old_meta)
