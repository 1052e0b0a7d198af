"""rosbag2's own zstd compression of MCAP storage: whole files and single messages, streamed.

``ros2 bag record --compression-mode file`` writes each file of the bag as ``NAME.mcap.zstd``:
:class:`ZstdMcapFile` reads one by decompressing it as a stream, record by record from the
start, and holds one record (a chunk) at a time; nothing is written anywhere. Every read
(the scan of its channels at opening, then each message read) decompresses the file afresh.
With ``--compression-mode message`` the ``.mcap`` files are ordinary but each message's bytes
are a zstd frame: :func:`decompress_message` undoes it. The sqlite3 storage's compression is
rosbags' reader's (see :mod:`occfuse.io.rosbag_container`).
"""

from __future__ import annotations

import io
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Header, Message, Schema, Statistics

from occfuse.errors import LogFormatError
from occfuse.io.mcap_container import (
    _MESSAGE,
    _RECORD,
    MAX_CHUNK_BYTES,
    MCAP_MAGIC,
    McapFile,
    SalvageReport,
    _parse_chunk,
    _read_up_to,
    chunk_data,
)

log = logging.getLogger(__name__)

_OP_HEADER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 1, 3, 4, 5
_OP_CHUNK, _OP_STATISTICS, _OP_FOOTER = 6, 11, 2


def decompress_message(data: bytes, limit: int = MAX_CHUNK_BYTES) -> bytes:
    """The bytes of one zstd-compressed message, never more than ``limit``.

    rosbag2 and rosbags write the decompressed size into the frame: it is checked against
    ``limit`` before anything is decompressed, and a cut or damaged frame is an error. A frame
    without it is decompressed as a stream, cut one byte past ``limit``.

    Raises
    ------
    ValueError
        The data is not a zstd frame, is damaged, or inflates to more than ``limit`` bytes.
    """
    import zstandard

    try:
        size = zstandard.frame_content_size(data)
        if size > limit:
            raise ValueError(
                f"zstd-compressed message claims {size} bytes, more than occfuse reads"
            )
        if size >= 0:
            return zstandard.ZstdDecompressor().decompress(data)
        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
            out = _read_up_to(reader, limit + 1)
    except zstandard.ZstdError as err:
        raise ValueError(f"damaged zstd-compressed message: {err}") from err
    if len(out) > limit:
        raise ValueError(f"zstd-compressed message inflates to more than {limit >> 20} MiB")
    return out


class _Damage(Exception):
    """Where and how the decompressed stream breaks (a cut file, damaged zstd data)."""

    def __init__(self, what: str, truncated: bool) -> None:
        super().__init__(what)
        self.truncated = truncated


class ZstdMcapFile(McapFile):
    """An MCAP file zstd-compressed as a whole (``NAME.mcap.zstd``), read as a stream.

    Its schemas, channels and statistics come from one streamed pass at opening. Messages are
    read linearly, in file order (rosbag2 writes them in log-time order). Offsets in errors
    are bytes of the decompressed MCAP data.
    """

    def __init__(self, path: Path, salvage: bool) -> None:  # (not McapFile's: no seeking)
        self._empty(path, salvage)
        for _ in self._walk(set(), SalvageReport()):
            pass

    def scan_channels(self) -> None:
        """Nothing to do: the opening pass has read them."""

    def messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[Channel, Schema | None, Message]]:
        """Messages of ``topics`` with ``start <= log_time < end``, in file order."""
        report = self.report = SalvageReport()
        if self.stats is not None:
            report.expected = int(self.stats.message_count)
        for msg in self._walk(None, report):
            if self._keep(msg, topics, start, end) and msg.channel_id in self.channels:
                yield self.channels[msg.channel_id], self._schema(msg.channel_id), msg

    def _walk(self, wanted: set[int] | None, report: SalvageReport) -> Iterator[Message]:
        """The messages (of channel ids ``wanted``; all with None), counted in ``report``;
        schemas, channels, header and statistics are kept as they come."""
        import zstandard

        pos = 0
        try:
            with (
                self.path.open("rb") as raw,
                zstandard.ZstdDecompressor().stream_reader(raw) as f,
            ):
                try:
                    magic = _read_up_to(f, len(MCAP_MAGIC))
                    if len(magic) < len(MCAP_MAGIC):
                        raise _Damage(
                            f"truncated: the decompressed log ends at byte {len(magic)}", True
                        )
                    if magic != MCAP_MAGIC:
                        raise LogFormatError(
                            "not an MCAP file once decompressed (bad magic bytes at offset 0)",
                            self.path,
                            "give the .mcap.zstd files `ros2 bag record` wrote, with their "
                            "metadata.yaml",
                        )
                    pos = len(MCAP_MAGIC)
                    while True:
                        op, body = _next_record(f, pos)
                        if op == _OP_FOOTER:
                            return
                        for msg in self._records(op, body, pos, wanted, report):
                            report.recovered += 1
                            yield msg
                        pos += 9 + len(body)
                except zstandard.ZstdError as err:
                    where = f" in the record at byte {pos} of the decompressed log" if pos else ""
                    raise _Damage(f"damaged zstd data{where}: {err}", False) from err
        except _Damage as err:
            if err.truncated:
                report.truncated_at = pos
            if not self.salvage:
                raise LogFormatError(
                    str(err), self.path, "rerun with --salvage to read the messages before it"
                ) from err
            log.warning("%s: %s; stopping there", self.path, err)

    def _records(
        self, op: int, body: bytes, pos: int, wanted: set[int] | None, report: SalvageReport
    ) -> list[Message]:
        """The messages of one record; the other records it holds are kept."""
        try:
            if op == _OP_CHUNK:
                chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                recs = _parse_chunk(chunk_data(chunk), wanted)
            elif op == _OP_MESSAGE:
                cid, seq, log_time, pub_time = _MESSAGE.unpack_from(body)
                recs = [
                    Message(
                        channel_id=cid,
                        sequence=seq,
                        log_time=log_time,
                        publish_time=pub_time,
                        data=body[_MESSAGE.size :],
                    )
                ]
                if wanted is not None and cid not in wanted:
                    recs = []
            elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_HEADER, _OP_STATISTICS):
                kind: Any = {
                    _OP_SCHEMA: Schema,
                    _OP_CHANNEL: Channel,
                    _OP_HEADER: Header,
                    _OP_STATISTICS: Statistics,
                }[op]
                recs = [kind.read(ReadDataStream(io.BytesIO(body)))]
            else:
                return []
        except Exception as err:  # damaged bytes raise anything
            what = f"damaged record at byte {pos} of the decompressed log: {type(err).__name__}"
            if not self.salvage:
                raise LogFormatError(f"{what}: {err}", self.path, "rerun with --salvage") from err
            report.bad_chunks.append((pos, f"{what}: {err}"))
            log.warning("%s: skipping %s", self.path, what)
            return []
        out: list[Message] = []
        for rec in recs:
            if isinstance(rec, Message):
                out.append(rec)
            elif isinstance(rec, Schema):
                self.schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                self.channels[rec.id] = rec
            elif isinstance(rec, Header):
                self.profile, self.library = rec.profile, rec.library
            elif isinstance(rec, Statistics):
                self.stats = rec
        return out


def _next_record(f: BinaryIO, pos: int) -> tuple[int, bytes]:
    """The opcode and body of the record at ``pos`` of the stream ``f``.

    Raises
    ------
    _Damage
        The stream ends before a footer or inside the record, or the record claims more
        than :data:`MAX_CHUNK_BYTES`.
    """
    head = _read_up_to(f, 9)
    if len(head) < 9:
        where = "without a footer" if not head else "inside a record header"
        raise _Damage(f"truncated: the decompressed log ends at byte {pos} {where}", True)
    op, length = _RECORD.unpack(head)
    if length > MAX_CHUNK_BYTES:
        raise _Damage(
            f"damaged record at byte {pos} of the decompressed log: it claims {length} bytes, "
            f"more than occfuse reads ({MAX_CHUNK_BYTES >> 20} MiB)",
            False,
        )
    body = _read_up_to(f, length)
    if len(body) < length:
        raise _Damage(
            f"truncated: the record at byte {pos} of the decompressed log needs {length} "
            f"bytes, the log ends at byte {pos + 9 + len(body)}",
            True,
        )
    return op, body
