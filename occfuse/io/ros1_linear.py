"""A ROS 1 bag (V2.0) read record by record from its start, without its index: the salvage.

rosbags' reader needs the index that a recorder writes when it closes the bag, so a bag whose
recording was killed (not indexed), a truncated bag and a bag with a damaged chunk cannot be
read with it. :func:`records` walks the file instead: every top-level record, and the
records inside each chunk (decompressed: none, bz2 or lz4), yielding connection and message
records in file order, which is the order a recorder received them in. A chunk that cannot be
read is skipped and noted in the :class:`~occfuse.io.mcap_container.SalvageReport`; a record
cut by the end of the file (or too damaged to find the next one) ends the read there.
"""

from __future__ import annotations

import bz2
import logging
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from occfuse.io.mcap_container import SalvageReport

log = logging.getLogger(__name__)

OP_MSGDATA, OP_CHUNK, OP_CONNECTION = 2, 5, 7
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
    from rosbags.rosbag1.reader import normalize
    from rosbags.typesys.msg import normalize_msgtype

    if op == OP_MSGDATA:
        sec, nsec = _TIME.unpack(f["time"])
        return MessageRecord(_U32.unpack(f["conn"])[0], sec * 1_000_000_000 + nsec, data)
    if op == OP_CONNECTION:
        d = fields(data)
        return Connection(
            _U32.unpack(f["conn"])[0],
            normalize(f["topic"].decode()),
            normalize_msgtype(d["type"].decode()),
            d.get("message_definition", b"").decode("utf-8", errors="replace"),
        )
    return None


def _decompress(compression: str, data: bytes) -> bytes:
    if compression == "none":
        return data
    if compression == "bz2":
        return bz2.decompress(data)
    if compression == "lz4":
        from lz4.frame import decompress

        return bytes(decompress(data))
    raise ValueError(f"chunk compression {compression!r} is not supported")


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


def records(path: Path, report: SalvageReport) -> Iterator[Connection | MessageRecord]:
    """Every connection and message record of the bag at ``path``, in file order.

    Damaged chunks are skipped and noted in ``report.bad_chunks``; the read stops at a record
    cut by the end of the file (``report.truncated_at``) or whose header cannot be parsed.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        f.readline()  # the "#ROSBAG V2.0" line, checked by the caller
        offset = f.tell()
        while offset < size:
            try:
                header, data, end = _read_record(f, offset, size)
            except EOFError:
                report.truncated_at = size
                log.warning("%s: truncated: record at byte %d is cut", path, offset)
                return
            except (ValueError, struct.error) as err:
                report.bad_chunks.append((offset, f"damaged record at byte {offset}: {err}"))
                log.warning("%s: damaged record at byte %d (%s); reading stops", path, offset, err)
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
                log.warning("%s: skipping %s", path, what)
            offset = end
