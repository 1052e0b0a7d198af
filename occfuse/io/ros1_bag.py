"""ROS 1 bags (format V2.0): their records, the index, and reads with and without it.

A bag is a ``#ROSBAG V2.0`` line and records (a header of ``name=value`` fields, then data):
the bag header (where the index is), chunks (compressed: none, bz2 or lz4) holding connection
and message records, per-chunk index records, and at the end the index: every connection and
one chunk-info record per chunk (its time range and message counts per connection).

:class:`Ros1Index` reads that index (a few records per chunk, never one per message), and
:func:`indexed_messages` streams the messages of the wanted connections chunk by chunk in
log-time order, holding only the chunks whose time ranges overlap: memory stays flat in the
bag's length (rosbags' reader keeps an entry per message). :func:`records` walks the file from
the start instead, without the index, for salvage: a bag whose recording was killed (not
indexed), a truncated bag, a bag with a damaged chunk. It yields connection and message records
in file order, which is the order a recorder received them in; a chunk that cannot be read is
skipped and noted in the :class:`~occfuse.io.mcap_container.SalvageReport`, and a record cut
by the end of the file ends the read there.
"""

from __future__ import annotations

import bz2
import heapq
import logging
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from occfuse.io.mcap_container import SalvageReport

log = logging.getLogger(__name__)

OP_MSGDATA, OP_BAGHEADER, OP_CHUNK, OP_CONNECTION, OP_CHUNK_INFO = 2, 3, 5, 7, 6
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")


@dataclass(frozen=True)
class Connection:
    """A ROS 1 connection record: id, topic, type (in ROS 2 form) and message definition."""

    id: int
    topic: str
    msgtype: str
    msgdef: str


@dataclass(frozen=True)
class MessageRecord:
    """A message data record: its connection id, receive time (ns) and serialised bytes."""

    conn: int
    time: int
    data: bytes


def fields(header: bytes) -> dict[str, bytes]:
    """A record header's ``name=value`` fields.

    Raises
    ------
    ValueError
        A field runs past the header or has no ``=``.
    """
    out: dict[str, bytes] = {}
    off = 0
    while off < len(header):
        if off + 4 > len(header):
            raise ValueError("record header ends inside a field length")
        (n,) = _U32.unpack_from(header, off)
        off += 4
        if off + n > len(header):
            raise ValueError("record header field runs past the header")
        key, sep, value = header[off : off + n].partition(b"=")
        if not sep:
            raise ValueError("record header field without '='")
        out[key.decode("ascii", errors="replace")] = value
        off += n
    return out


def _parse(op: int, f: dict[str, bytes], data: bytes) -> Connection | MessageRecord | None:
    if op == OP_MSGDATA:
        sec, nsec = _TIME.unpack(f["time"])
        return MessageRecord(_U32.unpack(f["conn"])[0], sec * 1_000_000_000 + nsec, data)
    if op == OP_CONNECTION:
        # the names as rosbags gives them: topics without doubled slashes, pkg/msg/Type
        from rosbags.rosbag1.reader import normalize
        from rosbags.typesys.msg import normalize_msgtype

        d = fields(data)
        return Connection(
            _U32.unpack(f["conn"])[0],
            normalize(f["topic"].decode()),
            normalize_msgtype(d["type"].decode()),
            d.get("message_definition", b"").decode("utf-8", errors="replace"),
        )
    return None


class CompressionError(ValueError):
    """A chunk compressed with a method this reader does not know."""


def _decompress(compression: str, data: bytes) -> bytes:
    if compression == "none":
        return data
    if compression == "bz2":
        return bz2.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return bytes(decompress(data))
    raise CompressionError(f"chunk compression {compression!r} is not supported")


def _chunk_records(data: bytes) -> list[Connection | MessageRecord]:
    """The connection and message records in a chunk's decompressed ``data``."""
    out: list[Connection | MessageRecord] = []
    off = 0
    while off < len(data):
        if off + 4 > len(data):
            raise ValueError(f"chunk ends inside a record at chunk byte {off}")
        (hlen,) = _U32.unpack_from(data, off)
        head_end = off + 4 + hlen
        if head_end + 4 > len(data):
            raise ValueError(f"record at chunk byte {off} runs past the chunk's end")
        f = fields(data[off + 4 : head_end])
        (dlen,) = _U32.unpack_from(data, head_end)
        end = head_end + 4 + dlen
        if end > len(data):
            raise ValueError(f"record at chunk byte {off} runs past the chunk's end")
        rec = _parse(f.get("op", b"\0")[0], f, data[head_end + 4 : end])
        if rec is not None:
            out.append(rec)
        off = end
    return out


def _read_record(f: BinaryIO, offset: int, size: int) -> tuple[dict[str, bytes], bytes, int]:
    """The header fields, data and end offset of the record at ``offset``.

    Raises
    ------
    EOFError
        The record is cut by the end of the file.
    ValueError
        Its header cannot be parsed.
    """
    f.seek(offset)
    head = f.read(4)
    if len(head) < 4:
        raise EOFError
    (hlen,) = _U32.unpack(head)
    if offset + 4 + hlen + 4 > size:
        raise EOFError
    header = fields(f.read(hlen))
    (dlen,) = _U32.unpack(f.read(4))
    end = offset + 8 + hlen + dlen
    if end > size:
        raise EOFError
    return header, f.read(dlen), end


def records(
    path: Path, report: SalvageReport, warn: bool = True
) -> Iterator[Connection | MessageRecord]:
    """Every connection and message record of the bag at ``path``, in file order.

    Damaged chunks are skipped and noted in ``report.bad_chunks``; the read stops at a record
    cut by the end of the file (``report.truncated_at``) or whose header cannot be parsed.
    Each is logged as a warning, unless ``warn`` is false.
    """
    log_warning = log.warning if warn else log.debug
    size = path.stat().st_size
    with path.open("rb") as f:
        f.readline()  # the "#ROSBAG V2.0" line, checked by the caller
        offset = f.tell()
        while offset < size:
            try:
                header, data, end = _read_record(f, offset, size)
            except EOFError:
                report.truncated_at = size
                log_warning("%s: truncated: record at byte %d is cut", path, offset)
                return
            except (ValueError, struct.error) as err:
                report.bad_chunks.append((offset, f"damaged record at byte {offset}: {err}"))
                log_warning("%s: damaged record at byte %d (%s); reading stops", path, offset, err)
                return
            op = header.get("op", b"\0")[0]
            try:
                if op == OP_CHUNK:
                    compression = header.get("compression", b"none").decode()
                    yield from _chunk_records(_decompress(compression, data))
                elif op in (OP_MSGDATA, OP_CONNECTION):
                    rec = _parse(op, header, data)
                    if rec is not None:
                        yield rec
            except Exception as err:  # noqa: BLE001 - damaged bytes raise anything
                what = f"damaged chunk at byte {offset}: {type(err).__name__}: {err}"
                report.bad_chunks.append((offset, what))
                log_warning("%s: skipping %s", path, what)
            offset = end


# ---------------------------------------------------------------------------------------------
# The index.


class BagIndexError(ValueError):
    """The bag's index cannot be used: ``reason`` is ``unindexed``, ``truncated`` or ``damaged``."""

    def __init__(self, reason: str, what: str) -> None:
        super().__init__(what)
        self.reason = reason


@dataclass(frozen=True)
class ChunkInfo:
    """A chunk-info record: where the chunk is, its time range (ns) and counts per connection."""

    pos: int
    start: int
    end: int
    counts: dict[int, int]


class Ros1Index:
    """The connections and chunk infos of an indexed bag, read from its index section.

    Raises
    ------
    BagIndexError
        Not indexed (``index_pos`` 0), the index past the end of the file or cut by it, or a
        damaged index record; :class:`ValueError` for an encrypted bag.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        size = path.stat().st_size
        self.connections: dict[int, Connection] = {}
        self.chunks: list[ChunkInfo] = []
        with path.open("rb") as f:
            f.readline()
            try:
                header, _, _ = _read_record(f, f.tell(), size)
            except (EOFError, ValueError, struct.error) as err:
                why = f" ({err})" if str(err) else " (the file ends inside it)"
                raise BagIndexError("damaged", f"its header record cannot be read{why}") from err
            if header.get("encryptor"):
                name = header["encryptor"].decode(errors="replace")
                raise ValueError(f"bag encryption {name!r} is not supported")
            try:
                (self.index_pos,) = struct.unpack("<Q", header["index_pos"])
                (n_conns,) = _U32.unpack(header["conn_count"])
                (n_chunks,) = _U32.unpack(header["chunk_count"])
            except (KeyError, struct.error) as err:
                raise BagIndexError("damaged", f"its header record lacks {err}") from err
            if self.index_pos == 0:
                raise BagIndexError("unindexed", "not indexed")
            if self.index_pos >= size:
                raise BagIndexError(
                    "truncated",
                    f"its index at byte {self.index_pos} is past the end of the file "
                    f"({size} bytes)",
                )
            offset = self.index_pos
            try:
                for _ in range(n_conns + n_chunks):
                    header, data, offset = _read_record(f, offset, size)
                    op = header.get("op", b"\0")[0]
                    if op == OP_CONNECTION:
                        rec = _parse(op, header, data)
                        assert isinstance(rec, Connection)
                        self.connections[rec.id] = rec
                    elif op == OP_CHUNK_INFO:
                        self.chunks.append(_chunk_info(header, data))
            except EOFError as err:
                raise BagIndexError(
                    "truncated", f"its index at byte {self.index_pos} is cut by the end of the file"
                ) from err
            except (ValueError, KeyError, struct.error, AssertionError) as err:
                raise BagIndexError("damaged", f"its index record at byte {offset}: {err}") from err

    def counts(self) -> dict[int, int]:
        """Messages per connection id."""
        out: dict[int, int] = {}
        for ci in self.chunks:
            for cid, n in ci.counts.items():
                out[cid] = out.get(cid, 0) + n
        return out


def _chunk_info(header: dict[str, bytes], data: bytes) -> ChunkInfo:
    (ver,) = _U32.unpack(header["ver"])
    if ver != 1:
        raise ValueError(f"chunk info version {ver} is not supported")
    (pos,) = struct.unpack("<Q", header["chunk_pos"])
    s_sec, s_nsec = _TIME.unpack(header["start_time"])
    e_sec, e_nsec = _TIME.unpack(header["end_time"])
    (count,) = _U32.unpack(header["count"])
    pairs = struct.unpack(f"<{2 * count}I", data[: 8 * count])
    return ChunkInfo(
        pos,
        s_sec * 1_000_000_000 + s_nsec,
        e_sec * 1_000_000_000 + e_nsec,
        dict(zip(pairs[::2], pairs[1::2], strict=True)),
    )


class ChunkError(ValueError):
    """A chunk that cannot be read: ``pos`` is its byte offset."""

    def __init__(self, pos: int, what: str) -> None:
        super().__init__(what)
        self.pos = pos


def _read_chunk(f: BinaryIO, pos: int, size: int) -> list[Connection | MessageRecord]:
    try:
        header, data, _ = _read_record(f, pos, size)
        if header.get("op", b"\0")[0] != OP_CHUNK:
            raise ValueError("no chunk record at this offset")
        return _chunk_records(_decompress(header.get("compression", b"none").decode(), data))
    except CompressionError:
        raise
    except EOFError as err:
        raise ChunkError(pos, "the chunk is cut by the end of the file") from err
    except Exception as err:  # damaged bytes raise anything
        raise ChunkError(pos, f"{type(err).__name__}: {err}") from err


def indexed_messages(
    index: Ros1Index, conns: set[int], start: int | None, end: int | None
) -> Iterator[MessageRecord]:
    """The messages of connections ``conns`` with ``start <= time < end``, in log-time order.

    Chunks are read in order of their start times; only those whose time ranges overlap are
    held at once (a heap orders their messages).

    Raises
    ------
    ChunkError, CompressionError
        A chunk cannot be read.
    """
    chunks = sorted(
        (
            ci
            for ci in index.chunks
            if conns & ci.counts.keys()
            and (start is None or ci.end >= start)
            and (end is None or ci.start < end)
        ),
        key=lambda ci: (ci.start, ci.pos),
    )
    size = index.path.stat().st_size
    heap: list[tuple[int, int, MessageRecord]] = []
    seq, i = 0, 0
    with index.path.open("rb") as f:
        while i < len(chunks) or heap:
            while i < len(chunks) and (not heap or chunks[i].start <= heap[0][0]):
                for rec in _read_chunk(f, chunks[i].pos, size):
                    if (
                        isinstance(rec, MessageRecord)
                        and rec.conn in conns
                        and (start is None or rec.time >= start)
                        and (end is None or rec.time < end)
                    ):
                        heapq.heappush(heap, (rec.time, seq, rec))
                        seq += 1
                i += 1
            if heap:
                yield heapq.heappop(heap)[2]
