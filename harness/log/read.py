"""Run logs read by channel and time window, decoded in vectorized blocks.

The cost follows what is asked for, not the size of the file:

- ``summary(path)`` (``manip info``) reads the footer, the summary section and the metadata
  records: channels, message counts, start and end. A file without a summary (a truncated log)
  is scanned record by record without decoding a message, and the result says it is partial.
- ``load(path, channels, start, end)`` reads only the chunks that hold the chosen channels inside
  the window (the summary's chunk indexes), and in each only the chosen messages (the chunk's
  message indexes: the offset and log time of every message of a channel).
- Messages of one fixed layout, as our per-step protobuf messages are (harness.log.templates), are
  decoded together: N messages of L bytes are an (N, L) byte array, and each double is a view of 8
  of its columns. The layout is found by walking the first message's protobuf wire format; another
  message has that layout only if its length, every byte that is not a value (tags, lengths, names)
  and the width of every varint are the same, which is checked for all of them at once. Messages of
  any other layout are decoded one by one with protobuf, so every file gives the same columns as a
  message-by-message decode.
- ``iter_blocks(path, channels, block)`` yields the same columns block by block, in bounded memory,
  for logs of any length.

Every chunk read is checked against its CRC; a complete load also checks the data section's CRC,
streamed. Declared sizes are bounded by the file's size before anything is allocated.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
import zstandard
from google.protobuf.descriptor import Descriptor, FieldDescriptor
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Chunk, Footer, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.summary import Summary

MAGIC = b"\x89MCAP0\r\n"
FOOTER_LEN = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_DATA_END = 0x05, 0x06, 0x07, 0x0F
MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log time, publish time
# what a damaged file makes the mcap library, zstandard and struct raise (not ValueError: the decoders'
# own refusals, such as a replay's joint names, pass through)
UNREADABLE = (McapError, EOFError, OSError, KeyError, struct.error, IndexError, UnicodeDecodeError, zstandard.ZstdError)


class LogError(ValueError):
    """A log that cannot be read: missing, truncated, corrupted, or not one of ours."""


# ---- the file's structure ----------------------------------------------------------


def _footer(f: BinaryIO, size: int) -> Footer | None:
    """The Footer, or None where the file does not end as a complete MCAP file does."""
    if size < 2 * len(MAGIC) + FOOTER_LEN:
        return None
    f.seek(size - len(MAGIC) - FOOTER_LEN)
    tail = f.read(FOOTER_LEN + len(MAGIC))
    if tail[-len(MAGIC) :] != MAGIC or tail[0] != 0x02:
        return None
    start, offset_start, crc = struct.unpack_from("<QQI", tail, 9)
    return Footer(summary_start=start, summary_offset_start=offset_start, summary_crc=crc)


def _crc_of_range(f: BinaryIO, start: int, stop: int, block: int = 1 << 20) -> int:
    f.seek(start)
    crc, left = 0, stop - start
    while left > 0:
        data = f.read(min(block, left))
        if not data:
            break
        crc = zlib.crc32(data, crc)
        left -= len(data)
    return crc


def _read_summary(f: BinaryIO, size: int, path: Path) -> Summary | None:
    """The summary section (CRC checked), None where the file has none; LogError where it is damaged."""
    foot = _footer(f, size)
    if foot is None:
        return None
    if foot.summary_start == 0:
        return Summary()  # complete, but written without a summary: everything is in the data section
    end = size - len(MAGIC) - FOOTER_LEN
    if not len(MAGIC) <= foot.summary_start <= end:
        raise LogError(f"{path}: the footer points outside the file (corrupted)")
    if foot.summary_crc and _crc_of_range(f, foot.summary_start, end + 9 + 16) != foot.summary_crc:
        raise LogError(f"{path}: not a complete MCAP log (the summary section fails its CRC)")
    f.seek(foot.summary_start)
    summary = Summary()
    raw = io.BytesIO(f.read(size - foot.summary_start))  # through the footer and the closing magic
    try:
        for rec in StreamReader(raw, skip_magic=True, record_size_limit=size).records:
            kind = type(rec).__name__
            if kind == "Schema":
                summary.schemas[rec.id] = rec
            elif kind == "Channel":
                summary.channels[rec.id] = rec
            elif kind == "ChunkIndex":
                summary.chunk_indexes.append(rec)
            elif kind == "AttachmentIndex":
                summary.attachment_indexes.append(rec)
            elif kind == "MetadataIndex":
                summary.metadata_indexes.append(rec)
            elif kind == "Statistics":
                summary.statistics = rec
    except UNREADABLE as e:
        raise LogError(f"{path}: the summary section cannot be read ({type(e).__name__}: {e})") from None
    return summary


def check_data_crc(f: BinaryIO, size: int, path: Path) -> None:
    """The data section's CRC (DataEnd), streamed: a complete load reads every byte anyway."""
    foot = _footer(f, size)
    if foot is None:
        raise LogError(f"{path}: not a complete MCAP log (the file does not end with a footer and the MCAP magic)")
    end = (foot.summary_start or size - len(MAGIC) - FOOTER_LEN) - 13
    if end < len(MAGIC):
        raise LogError(f"{path}: not a complete MCAP log (no data section)")
    f.seek(end)
    rec = f.read(13)
    if len(rec) < 13 or rec[0] != OP_DATA_END:
        raise LogError(f"{path}: not a complete MCAP log (no DataEnd record where the footer says the data ends)")
    (crc,) = struct.unpack_from("<I", rec, 9)
    if crc and _crc_of_range(f, 0, end) != crc:
        raise LogError(f"{path}: not a complete MCAP log (the data section fails its CRC: corrupted)")


def _record_at(f: BinaryIO, offset: int, size: int, opcode: int, limit: int) -> bytes:
    """The body of the record of ``opcode`` at ``offset`` (its declared length bounded by ``limit``)."""
    f.seek(offset)
    head = f.read(9)
    if len(head) < 9 or head[0] != opcode:
        raise LogError(f"record at byte {offset}: expected opcode {opcode:#x}")
    (length,) = struct.unpack_from("<Q", head, 1)
    if length > min(limit, size - offset - 9):
        raise LogError(f"record at byte {offset}: declared length {length} exceeds the file")
    body = f.read(length)
    if len(body) < length:
        raise LogError(f"record at byte {offset}: cut short")
    return body


def _chunk_bytes(chunk: Chunk, size_limit: int) -> np.ndarray:
    """A chunk's records, decompressed (bounded by its declared size) and checked against its CRC."""
    if chunk.uncompressed_size > size_limit:
        raise LogError(f"a chunk declares {chunk.uncompressed_size} bytes, more than the bound {size_limit}")
    if chunk.compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=chunk.uncompressed_size)
    elif chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        data = lz4.frame.decompress(chunk.data)
    else:
        raise LogError(f"unknown chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise LogError(f"a chunk decompresses to {len(data)} bytes, not the {chunk.uncompressed_size} it declares")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise LogError("a chunk fails its CRC (corrupted)")
    return np.frombuffer(data, dtype=np.uint8)


def _index_entries(body: bytes) -> tuple[int, np.ndarray]:
    """A MessageIndex record's body: its channel and an (N, 2) array of (log time, offset)."""
    channel, nbytes = struct.unpack_from("<HI", body, 0)
    if nbytes % 16 or 6 + nbytes > len(body):
        raise LogError("a message index is malformed")
    return channel, np.frombuffer(body, dtype="<u8", count=nbytes // 8, offset=6).reshape(-1, 2)


def _scan_chunk(data: np.ndarray, schemas: dict[int, Schema], channels: dict[int, Channel]) -> dict[int, np.ndarray]:
    """A chunk's records walked one by one: its Schema and Channel records registered, and the
    message indexes rebuilt (for a chunk whose indexes were cut off)."""
    raw = data.tobytes()
    found: dict[int, list[tuple[int, int]]] = {}
    p = 0
    while p + 9 <= len(raw):
        op = raw[p]
        (length,) = struct.unpack_from("<Q", raw, p + 1)
        if p + 9 + length > len(raw):
            break
        if op == OP_MESSAGE and length >= MESSAGE_HEADER - 9:
            ch, _, t = struct.unpack_from("<HIQ", raw, p + 9)
            found.setdefault(ch, []).append((t, p))
        elif op == 0x03:
            rec = Schema.read(ReadDataStream(io.BytesIO(raw[p + 9 : p + 9 + length])))
            schemas[rec.id] = rec
        elif op == 0x04:
            rec = Channel.read(ReadDataStream(io.BytesIO(raw[p + 9 : p + 9 + length])))
            channels[rec.id] = rec
        p += 9 + length
    return {ch: np.array(v, dtype=np.uint64).reshape(-1, 2) for ch, v in found.items()}


# ---- where the messages are --------------------------------------------------------


@dataclass
class Source:
    """A log opened for reading: its channels and schemas, metadata, attachments, and a way to
    visit its chunks (from the summary, or, where there is none, by streaming the file)."""

    path: Path
    f: BinaryIO
    size: int
    summary: Summary | None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    truncated: bool = False

    def topics(self) -> dict[str, int]:
        return {ch.topic: cid for cid, ch in self.channels.items()}

    def chunks(
        self, wanted: set[int], t0: int | None, t1: int | None
    ) -> Iterator[tuple[np.ndarray, dict[int, np.ndarray]]]:
        """(chunk bytes, {channel: (N, 2) log time and offset, in file order}) for every chunk that
        holds a wanted channel and overlaps [t0, t1] (ns)."""
        if self.summary is not None and self.summary.chunk_indexes:
            yield from self._indexed_chunks(wanted, t0, t1)
        else:
            yield from self._streamed_chunks(wanted, t0, t1)

    def counts(self, wanted: set[int], start: float | None, end: float | None) -> dict[int, int] | None:
        """Messages per wanted channel in [start, end] from the message indexes alone (no chunk is
        read), so that the columns can be allocated once; None without a summary."""
        if self.summary is None or not self.summary.chunk_indexes:
            return None
        out = dict.fromkeys(wanted, 0)
        for ci in self.summary.chunk_indexes:
            for cid in wanted & set(ci.message_index_offsets):
                if (start is not None and ci.message_end_time * 1e-9 < start - 1e-6) or (
                    end is not None and ci.message_start_time * 1e-9 > end + 1e-6
                ):
                    continue
                body = _record_at(
                    self.f, ci.message_index_offsets[cid], self.size, OP_MESSAGE_INDEX, ci.message_index_length
                )
                out[cid] += int(_in_window(_index_entries(body)[1], start, end).sum())
        return out

    def _indexed_chunks(self, wanted: set[int], t0: int | None, t1: int | None):  # type: ignore[no-untyped-def]
        assert self.summary is not None
        for ci in sorted(self.summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            have = wanted & set(ci.message_index_offsets)
            if (
                not have
                or (t0 is not None and ci.message_end_time < t0)
                or (t1 is not None and ci.message_start_time > t1)
            ):
                continue
            body = _record_at(self.f, ci.chunk_start_offset, self.size, OP_CHUNK, ci.chunk_length)
            data = _chunk_bytes(Chunk.read(ReadDataStream(io.BytesIO(body))), self.size * 64)
            index = {}
            for cid in have:
                ch, entries = _index_entries(
                    _record_at(
                        self.f, ci.message_index_offsets[cid], self.size, OP_MESSAGE_INDEX, ci.message_index_length
                    )
                )
                if ch != cid:
                    raise LogError("a chunk's message index names another channel (corrupted)")
                index[cid] = entries
            yield data, index

    def _streamed_chunks(self, wanted: set[int], t0: int | None, t1: int | None):  # type: ignore[no-untyped-def]
        """No summary: the file's records in order; a chunk's message indexes follow it. A chunk is
        walked record by record only where it may hold a channel not seen yet, or lost its indexes."""
        self.f.seek(0)
        pending: list = []  # type: ignore[type-arg]  # [chunk bytes, {channel: entries}, overlaps the window]
        complete = False

        def finish(indexed: bool):  # type: ignore[no-untyped-def]
            data, index, inside = pending
            if not indexed or any(c not in self.channels for c in index):
                found = _scan_chunk(data, self.schemas, self.channels)
                index = index if indexed else found
            if inside:
                return data, {c: e for c, e in index.items() if c in wanted}
            return None

        try:
            for rec in StreamReader(self.f, emit_chunks=True, validate_crcs=False, record_size_limit=self.size).records:
                if isinstance(rec, Chunk):
                    if pending and (got := finish(True)) is not None:
                        yield got
                    inside = not (
                        (t0 is not None and rec.message_end_time < t0)
                        or (t1 is not None and rec.message_start_time > t1)
                    )
                    pending = [_chunk_bytes(rec, self.size * 64), {}, inside]
                elif isinstance(rec, MessageIndex) and pending:
                    pending[1][rec.channel_id] = np.array(rec.records, dtype=np.uint64).reshape(-1, 2)
                elif isinstance(rec, Schema):
                    self.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    self.channels[rec.id] = rec
                elif type(rec).__name__ in ("DataEnd", "Footer"):
                    complete = True
        except UNREADABLE:
            self.truncated = True
        except LogError:
            self.truncated = True
        if not complete:
            self.truncated = True
        if pending and (got := finish(not self.truncated)) is not None:
            yield got


def open_source(path: str | Path, allow_truncated: bool = False) -> Source:
    """Open a log: its summary if it has one. Without one (a truncated file) LogError, unless
    ``allow_truncated``: then the file is streamed and its readable prefix used."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if path.is_dir():
        raise LogError(f"{path}: is a directory, not an MCAP log")
    f = open(path, "rb")
    size = path.stat().st_size
    if f.read(len(MAGIC)) != MAGIC:
        f.close()
        raise LogError(f"{path}: not an MCAP file (no MCAP magic at the start)" if size else f"{path}: an empty file")
    try:
        summary = _read_summary(f, size, path)
    except LogError:
        f.close()
        raise
    if summary is None and not allow_truncated:
        f.close()
        raise LogError(f"{path}: not a complete MCAP log (no footer: truncated?)")
    src = Source(path, f, size, summary)
    if summary is not None and summary.chunk_indexes:
        src.schemas, src.channels = dict(summary.schemas), dict(summary.channels)
    else:  # channels and schemas are in the data section: collect them with a scan that decodes nothing
        for _ in src._streamed_chunks(set(), None, None):
            pass
        src.truncated = summary is None
    return src


def read_extras(src: Source) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
    """Metadata and attachments: through the summary's indexes, or by a scan of the records."""
    meta: dict[str, dict[str, str]] = {}
    att: dict[str, bytes] = {}
    s = src.summary
    try:
        if s is not None and (s.metadata_indexes or s.attachment_indexes or s.chunk_indexes):
            for mi in s.metadata_indexes:
                body = _record_at(src.f, mi.offset, src.size, 0x0C, mi.length)
                rec = Metadata.read(ReadDataStream(io.BytesIO(body)))
                meta[rec.name] = dict(rec.metadata)
            for ai in s.attachment_indexes:
                body = _record_at(src.f, ai.offset, src.size, 0x09, ai.length)
                a = Attachment.read(ReadDataStream(io.BytesIO(body)))
                att[a.name] = bytes(a.data)
            return meta, att
        src.f.seek(0)
        for rec in StreamReader(src.f, emit_chunks=True, validate_crcs=True, record_size_limit=src.size).records:
            if isinstance(rec, Metadata):
                meta[rec.name] = dict(rec.metadata)
            elif isinstance(rec, Attachment):
                att[rec.name] = bytes(rec.data)
    except UNREADABLE:
        src.truncated = True
    return meta, att


# ---- decoding: one layout for many messages -----------------------------------------

_F64 = {FieldDescriptor.TYPE_DOUBLE: "<f8", FieldDescriptor.TYPE_FIXED64: "<u8", FieldDescriptor.TYPE_SFIXED64: "<i8"}
_F32 = {FieldDescriptor.TYPE_FLOAT: "<f4", FieldDescriptor.TYPE_FIXED32: "<u4", FieldDescriptor.TYPE_SFIXED32: "<i4"}
_VARINT = {
    FieldDescriptor.TYPE_BOOL: np.bool_,
    FieldDescriptor.TYPE_INT32: np.int64,
    FieldDescriptor.TYPE_INT64: np.int64,
    FieldDescriptor.TYPE_UINT32: np.int64,
    FieldDescriptor.TYPE_UINT64: np.uint64,
    FieldDescriptor.TYPE_ENUM: np.int64,
    FieldDescriptor.TYPE_SINT32: "zigzag",  # sint32 / sint64: zigzag varints, (v >> 1) ^ -(v & 1)
    FieldDescriptor.TYPE_SINT64: "zigzag",
}
Path_ = tuple[tuple[str, int | None], ...]


class IrregularError(Exception):
    """A message whose wire format the vectorized decoder does not take (decoded one by one)."""


def _varint(b: bytes, p: int) -> tuple[int, int]:
    v = shift = 0
    while True:
        if p >= len(b) or shift > 63:
            raise IrregularError
        c = b[p]
        v |= (c & 0x7F) << shift
        p += 1
        if c < 0x80:
            return v, p
        shift += 7


def _walk(b: bytes, p: int, end: int, desc: Descriptor, path: Path_, leaves: list) -> None:  # type: ignore[type-arg]
    """Every value of a message: (path, offset, kind), kind a dtype (fixed width) or (dtype, width)
    for a varint; everything else (tags, lengths, strings) is the layout's skeleton."""
    seen: dict[int, int] = {}
    while p < end:
        key, p = _varint(b, p)
        f = desc.fields_by_number.get(key >> 3)
        wt = key & 7
        if f is None:
            raise IrregularError
        k = seen.get(f.number, 0) if f.is_repeated else None
        if f.is_repeated and not (wt == 2 and f.type in (*_F64, *_F32, *_VARINT)):
            seen[f.number] = k + 1  # type: ignore[operator]
        here = (*path, (f.name, k))
        if wt == 1 and f.type in _F64:
            leaves.append((here, p, _F64[f.type]))
            p += 8
        elif wt == 5 and f.type in _F32:
            leaves.append((here, p, _F32[f.type]))
            p += 4
        elif wt == 0 and f.type in _VARINT:
            q = p
            _, p = _varint(b, p)
            leaves.append((here, q, (_VARINT[f.type], p - q)))
        elif wt == 2:
            n, p = _varint(b, p)
            stop = p + n
            if stop > end:
                raise IrregularError
            if f.type == FieldDescriptor.TYPE_MESSAGE:
                _walk(b, p, stop, f.message_type, here, leaves)
            elif f.is_repeated and f.type in (*_F64, *_F32, *_VARINT):  # packed
                j = seen.get(f.number, 0)
                while p < stop:
                    at = (*path, (f.name, j))
                    if f.type in _F64:
                        leaves.append((at, p, _F64[f.type]))
                        p += 8
                    elif f.type in _F32:
                        leaves.append((at, p, _F32[f.type]))
                        p += 4
                    else:
                        q = p
                        _, p = _varint(b, p)
                        leaves.append((at, q, (_VARINT[f.type], p - q)))
                    j += 1
                seen[f.number] = j
                if p != stop:
                    raise IrregularError
            elif f.type not in (FieldDescriptor.TYPE_STRING, FieldDescriptor.TYPE_BYTES):
                raise IrregularError
            p = stop
        else:
            raise IrregularError
    if p != end:
        raise IrregularError


@dataclass
class Layout:
    """The fixed layout of one message length on one channel (see the module's docstring)."""

    length: int
    skeleton: np.ndarray  # positions of the bytes every message of the layout shares
    skeleton_bytes: np.ndarray
    varints: list[tuple[int, int]]  # (offset, width) of every varint value
    columns: dict[str, tuple[int, Any]]  # column -> (offset, kind)
    constants: dict[str, Any]  # columns whose fields the first message leaves out (defaults)
    order: list[str]  # the columns in the order of the per-message decode

    def fits(self, m: np.ndarray) -> np.ndarray:
        ok = (m[:, self.skeleton] == self.skeleton_bytes).all(axis=1)
        for off, w in self.varints:
            if w > 1:
                ok &= (m[:, off : off + w - 1] >= 0x80).all(axis=1)
            ok &= m[:, off + w - 1] < 0x80
        return ok

    def decode(self, m: np.ndarray) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for name, (off, kind) in self.columns.items():
            if isinstance(kind, str):
                width = np.dtype(kind).itemsize
                out[name] = np.ascontiguousarray(m[:, off : off + width]).view(kind)[:, 0].astype(kind[1:], copy=False)
            else:
                dtype, w = kind
                v = np.zeros(m.shape[0], dtype=np.uint64)
                for j in range(w):
                    v |= (m[:, off + j].astype(np.uint64) & np.uint64(0x7F)) << np.uint64(7 * j)
                if isinstance(dtype, str):  # zigzag
                    out[name] = (v >> np.uint64(1)).astype(np.int64) ^ -(v & np.uint64(1)).astype(np.int64)
                else:
                    out[name] = v.astype(dtype)
        for name, value in self.constants.items():
            out[name] = np.full(m.shape[0], value)
        return {k: out[k] for k in self.order}


Namer = Callable[[Path_, Any], "str | None"]


def make_layout(data: bytes, cls: Any, namer: Namer, slow: Callable[[bytes], dict[str, Any] | None]) -> Layout | None:
    """The layout of ``data`` (one message of ``cls``), or None if it cannot be vectorized."""
    leaves: list = []  # type: ignore[type-arg]
    try:
        _walk(data, 0, len(data), cls.DESCRIPTOR, (), leaves)
    except IrregularError:
        return None
    msg = cls.FromString(data)
    reference = slow(data)
    if reference is None:
        return None
    columns: dict[str, tuple[int, Any]] = {}
    value = np.ones(len(data), dtype=bool)
    varints = []
    for path, off, kind in leaves:
        width = np.dtype(kind).itemsize if isinstance(kind, str) else kind[1]
        value[off : off + width] = False
        if not isinstance(kind, str):
            varints.append((off, width))
        name = namer(path, msg)
        if name is not None:
            if name in columns or name not in reference:
                return None
            columns[name] = (off, kind)
    columns = {k: columns[k] for k in reference if k in columns}  # the per-message decode's order
    constants = {k: v for k, v in reference.items() if k not in columns}
    skeleton = np.flatnonzero(value)
    buf = np.frombuffer(data, dtype=np.uint8)
    lay = Layout(len(data), skeleton, buf[skeleton].copy(), varints, columns, constants, list(reference))
    got = lay.decode(buf[None, :])  # the first message decodes as protobuf decodes it
    if any(got[k][0] != v and not (v != v and got[k][0] != got[k][0]) for k, v in reference.items()):
        return None
    return lay


# ---- columns per schema (the names harness.load has always given) ------------------------

_JOINT = {"position": "q", "velocity": "qd", "acceleration": "qdd", "effort": "tau"}
_POSE = {
    ("position", "x"): "p_tool[1]",
    ("position", "y"): "p_tool[2]",
    ("position", "z"): "p_tool[3]",
    ("orientation", "w"): "quat_tool[1]",
    ("orientation", "x"): "quat_tool[2]",
    ("orientation", "y"): "quat_tool[3]",
    ("orientation", "z"): "quat_tool[4]",
}


def namer_for(schema: str) -> Namer:
    def joint_states(path: Path_, msg: Any) -> str | None:
        if len(path) == 2 and path[0][0] == "joints" and path[1][0] in _JOINT:
            return f"{_JOINT[path[1][0]]}[{path[0][1] + 1}]"  # type: ignore[operator]
        return None

    def transforms(path: Path_, msg: Any) -> str | None:
        if len(path) == 3 and path[0][0] == "transforms" and path[1][0] in ("translation", "rotation"):
            child = msg.transforms[path[0][1]].child_frame_id
            return f"{child}.{'' if path[1][0] == 'translation' else 'q'}{path[2][0]}"
        return None

    def pose(path: Path_, msg: Any) -> str | None:
        if len(path) == 3 and path[0][0] == "pose":
            return _POSE.get((path[1][0], path[2][0]))
        return None

    def flat(path: Path_, msg: Any) -> str | None:
        if len(path) != 1 or path[0][0] in ("timestamp", "name"):
            return None
        name, k = path[0]
        return name if k is None else f"{name}[{k + 1}]"

    return {
        "foxglove.JointStates": joint_states,
        "foxglove.FrameTransforms": transforms,
        "foxglove.PoseInFrame": pose,
    }.get(schema, flat)


# ---- a channel's messages as columns -------------------------------------------------------


@dataclass
class Columns:
    """Messages of one channel: log times (ns) and columns, in file order."""

    t_ns: np.ndarray
    columns: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.t_ns)


@dataclass
class ChannelDecoder:
    """Decodes a channel's messages, vectorized where a layout fits (layouts kept per length)."""

    cls: Any  # the protobuf class; None: every message through ``slow`` (JSON, CDR)
    namer: Namer
    slow: Callable[[bytes], dict[str, Any] | None]
    raw: bool = False  # the messages' bytes themselves, as column "_raw" (objects)
    layouts: dict[int, Layout | None] = field(default_factory=dict)

    def decode(self, data: np.ndarray, entries: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Messages at the offsets of ``entries`` (log time, offset) in one chunk's bytes."""
        off = entries[:, 1].astype(np.int64)
        if off.size == 0:
            return np.zeros(0, dtype=np.int64), {}
        if (off < 0).any() or (off + MESSAGE_HEADER > data.size).any() or (data[off] != OP_MESSAGE).any():
            raise LogError("a message index points at no message (corrupted)")
        length = np.ascontiguousarray(data[off[:, None] + np.arange(1, 9)]).view("<u8")[:, 0].astype(np.int64)
        if (length < MESSAGE_HEADER - 9).any() or (off + 9 + length > data.size).any():
            raise LogError("a message runs past its chunk (corrupted)")
        t_ns = np.ascontiguousarray(data[off[:, None] + np.arange(15, 23)]).view("<u8")[:, 0].astype(np.int64)
        size = length - (MESSAGE_HEADER - 9)
        cols: dict[str, np.ndarray] = {}
        n = off.size

        def put(rows: np.ndarray, values: dict[str, np.ndarray]) -> None:
            for k, v in values.items():
                col = cols.get(k)
                if col is None:
                    col = cols[k] = np.full(n, np.nan) if v.dtype.kind == "f" else np.zeros(n, dtype=v.dtype)
                col[rows] = v

        if self.raw or self.cls is None:
            raw = [
                data[o + MESSAGE_HEADER : o + MESSAGE_HEADER + s].tobytes()
                for o, s in zip(off.tolist(), size.tolist(), strict=True)
            ]
            if self.raw:
                return t_ns, {"_raw": np.array([*raw, None], dtype=object)[:-1]}
            for r, b in enumerate(raw):
                values = self.slow(b)
                if values:
                    put(np.array([r]), {k: np.array([v]) for k, v in values.items()})
            return t_ns, cols
        for L in np.unique(size).tolist():
            rows = np.flatnonzero(size == L)
            m = data[(off[rows] + MESSAGE_HEADER)[:, None] + np.arange(L)]
            if L not in self.layouts:
                self.layouts[L] = make_layout(m[0].tobytes(), self.cls, self.namer, self.slow)
            lay = self.layouts[L]
            fit = lay.fits(m) if lay is not None else np.zeros(rows.size, dtype=bool)
            if fit.any():
                put(rows[fit], lay.decode(m[fit]))  # type: ignore[union-attr]
            for r in np.flatnonzero(~fit).tolist():
                values = self.slow(m[r].tobytes())
                if values:
                    put(rows[r : r + 1], {k: np.array([v]) for k, v in values.items()})
        return t_ns, cols


def _concat(pieces: list[tuple[np.ndarray, dict[str, np.ndarray]]]) -> Columns:
    if not pieces:
        return Columns(np.zeros(0, dtype=np.int64), {})
    t = np.concatenate([p[0] for p in pieces])
    names: list[str] = []
    for _, c in pieces:
        names += [k for k in c if k not in names]
    out = {}
    for k in names:
        parts = []
        for tt, c in pieces:
            parts.append(c[k] if k in c else np.full(tt.size, np.nan))
        out[k] = np.concatenate(parts)
    return Columns(t, out)


def _in_window(entries: np.ndarray, start: float | None, end: float | None) -> np.ndarray:
    sec = entries[:, 0].astype(np.int64) * 1e-9
    keep = np.ones(len(entries), dtype=bool)
    if start is not None:
        keep &= sec >= start
    if end is not None:
        keep &= sec <= end
    return keep


class Filling:
    """Columns allocated once for a known number of messages and filled chunk by chunk (peak memory:
    the result, not the result and its pieces)."""

    def __init__(self, total: int) -> None:
        self.total, self.n = total, 0
        self.t_ns = np.zeros(total, dtype=np.int64)
        self.columns: dict[str, np.ndarray] = {}

    def add(self, t_ns: np.ndarray, cols: dict[str, np.ndarray]) -> None:
        k = t_ns.size
        if self.n + k > self.total:
            raise LogError("more messages than the message indexes counted (corrupted)")
        self.t_ns[self.n : self.n + k] = t_ns
        for name, v in cols.items():
            col = self.columns.get(name)
            if col is None:
                col = np.full(self.total, np.nan) if v.dtype.kind == "f" else np.zeros(self.total, dtype=v.dtype)
                if v.dtype.kind == "O":
                    col = np.empty(self.total, dtype=object)
                self.columns[name] = col
            col[self.n : self.n + k] = v
        self.n += k

    def result(self) -> Columns:
        if self.n != self.total:
            return Columns(self.t_ns[: self.n], {k: v[: self.n] for k, v in self.columns.items()})
        return Columns(self.t_ns, self.columns)


def read_columns(
    src: Source,
    decoders: dict[int, ChannelDecoder],
    start: float | None = None,
    end: float | None = None,
    block: int | None = None,
) -> Iterator[dict[int, Columns]]:
    """The chosen channels' messages in [start, end] (s, inclusive, as DataFrame.loc slices):
    everything at once (block None), or in blocks of about ``block`` messages per channel."""
    t0 = None if start is None else int(np.floor(start * 1e9)) - 1
    t1 = None if end is None else int(np.ceil(end * 1e9)) + 1
    pieces: dict[int, list[tuple[np.ndarray, dict[str, np.ndarray]]]] = {c: [] for c in decoders}
    counts = dict.fromkeys(decoders, 0)
    filling: dict[int, Filling] | None = None
    try:
        if block is None:
            totals = src.counts(set(decoders), start, end)
            filling = None if totals is None else {c: Filling(totals[c]) for c in decoders}
        for data, index in src.chunks(set(decoders), t0, t1):
            for cid, entries in index.items():
                entries = entries[np.argsort(entries[:, 1], kind="stable")]  # file order
                keep = _in_window(entries, start, end)
                if keep.any():
                    t_ns, cols = decoders[cid].decode(data, entries[keep])
                    if filling is not None:
                        filling[cid].add(t_ns, cols)
                    else:
                        pieces[cid].append((t_ns, cols))
                    counts[cid] += t_ns.size
            if block is not None and any(c >= block for c in counts.values()):
                yield {c: _concat(p) for c, p in pieces.items() if p}
                pieces = {c: [] for c in decoders}
                counts = dict.fromkeys(decoders, 0)
    except LogError as e:
        raise LogError(f"{src.path}: {e}") from None
    except UNREADABLE as e:
        if not src.truncated:
            raise LogError(f"{src.path}: not a complete MCAP log ({type(e).__name__}: {e})") from None
    if filling is not None:
        yield {c: f.result() for c, f in filling.items()}
    elif block is None or any(pieces.values()):
        yield {c: _concat(p) for c, p in pieces.items()}


def select_channels(src: Source, channels: Iterable[str] | None) -> dict[int, Channel]:
    """The channels asked for, by topic (all where None); an unknown topic is a LogError."""
    by_topic = src.topics()
    if channels is None:
        return dict(src.channels)
    wanted = list(channels)
    unknown = [c for c in wanted if c not in by_topic]
    if unknown:
        raise LogError(f"{src.path}: no channel {', '.join(unknown)} (it has: {', '.join(sorted(by_topic))})")
    return {by_topic[c]: src.channels[by_topic[c]] for c in wanted}


def summary_counts(src: Source) -> tuple[dict[str, int], dict[str, tuple[int, int]]]:
    """Message counts per topic, and the first and last log time (ns) of each: from the summary's
    statistics and the first and last chunk's message indexes, or, without a summary, from a scan
    of the readable prefix (chunks decompressed one at a time, no message decoded)."""
    counts: dict[str, int] = {}
    spans: dict[str, tuple[int, int]] = {}
    topic = {cid: ch.topic for cid, ch in src.channels.items()}
    s = src.summary
    if s is not None and s.statistics is not None and s.chunk_indexes and not src.truncated:
        for cid, n in s.statistics.channel_message_counts.items():
            counts[topic.get(cid, f"channel {cid}")] = n
        order = sorted(s.chunk_indexes, key=lambda c: c.chunk_start_offset)
        for cid in src.channels:
            holding = [ci for ci in order if cid in ci.message_index_offsets]
            if not holding:
                continue
            times = []
            for ci in {id(holding[0]): holding[0], id(holding[-1]): holding[-1]}.values():
                body = _record_at(
                    src.f, ci.message_index_offsets[cid], src.size, OP_MESSAGE_INDEX, ci.message_index_length
                )
                times.append(_index_entries(body)[1][:, 0])
            allt = np.concatenate(times)
            if allt.size:
                spans[topic[cid]] = (int(allt.min()), int(allt.max()))
        return counts, spans
    for _, index in src.chunks(set(src.channels), None, None):
        for cid, entries in index.items():
            name = topic.get(cid, f"channel {cid}")
            counts[name] = counts.get(name, 0) + len(entries)
            if len(entries):
                lo, hi = int(entries[:, 0].min()), int(entries[:, 0].max())
                a, b = spans.get(name, (lo, hi))
                spans[name] = (min(a, lo), max(b, hi))
    return counts, spans


def json_decoder(topic: str) -> Callable[[bytes], dict[str, Any] | None]:
    def decode(data: bytes) -> dict[str, Any] | None:
        from .load import flat_columns

        msg = json.loads(data)
        if topic == "/robot_description":
            return None
        return flat_columns({k: v for k, v in msg.items() if k not in ("timestamp", "name")})

    return decode
