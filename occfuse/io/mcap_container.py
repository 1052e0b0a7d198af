"""The MCAP container: records, chunks, decompression and the salvage of damaged files.

:class:`McapFile` reads one ``.mcap`` file's header and summary (checking the footer, the
summary CRC and the chunk index) and iterates its messages as stored, in log-time order: from
the chunk index, one chunk at a time (only chunks whose time ranges overlap are held
together), or record by record from the start for a file without an index and for salvage.
Damage raises a one-line :class:`~occfuse.errors.LogFormatError` naming the file and the
byte offset; with ``salvage`` damaged chunks are skipped, reading stops at the truncation and
:class:`SalvageReport` tells what was recovered. Decoding the messages is
:mod:`occfuse.io.decode`'s; :class:`occfuse.io.logs.LogReader` puts the two together.
"""

from __future__ import annotations

import heapq
import io
import logging
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import MAGIC_SIZE, StreamReader

from occfuse.errors import LogFormatError

log = logging.getLogger(__name__)

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER_RECORD = 1 + 8 + 8 + 8 + 4
_OP_CHUNK, _OP_MESSAGE, _OP_SCHEMA, _OP_CHANNEL, _OP_FOOTER, _OP_DATA_END = 6, 5, 3, 4, 2, 15
_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time

MAX_CHUNK_BYTES = 256 << 20
"""The largest uncompressed chunk read (256 MiB). Writers cut chunks at a few MiB; a chunk is
larger only when one message is (a raw 4K RGB image is 25 MB, a dense point cloud some
100 MB). A chunk claiming more is refused before anything is decompressed, and decompression
streams and stops one byte past the claim, so a compression bomb (a few kB of zstd that
inflate to GiB) costs about twice the claimed size at most (the chunk and its messages),
never what it would inflate to."""


class ChunkTooLargeError(ValueError):
    """A chunk claims, or decompresses to, more than :data:`MAX_CHUNK_BYTES`."""


def chunk_data(chunk: Chunk, limit: int = MAX_CHUNK_BYTES) -> bytes:
    """The decompressed bytes of ``chunk``, checked against its claimed size and CRC.

    Decompression streams and never produces more than ``min(claimed size, limit) + 1`` bytes.

    Raises
    ------
    ChunkTooLargeError
        The claimed uncompressed size is over ``limit``.
    ValueError
        An unknown compression, data that decompresses to another size than claimed, or a
        CRC mismatch.
    """
    size = int(chunk.uncompressed_size)
    if size > limit:
        raise ChunkTooLargeError(
            f"chunk claims {size} bytes uncompressed, more than occfuse reads ({limit >> 20} MiB)"
        )
    if chunk.compression == "zstd":
        import zstandard

        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as reader:
            data = _read_up_to(reader, size + 1)
    elif chunk.compression == "lz4":
        import lz4.frame

        data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size + 1)
    elif chunk.compression == "":
        data = bytes(chunk.data)
    else:
        raise ValueError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != size:
        more = "more" if len(data) > size else f"{len(data)}"
        raise ValueError(f"chunk decompresses to {more} bytes, not the {size} it claims")
    if chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        raise ValueError("chunk data fails its CRC check")
    return data


def _read_up_to(reader: Any, n: int) -> bytes:
    """Up to ``n`` bytes from a stream (which may return fewer per call)."""
    parts, left = [], n
    while left > 0:
        block = reader.read(min(left, 1 << 24))
        if not block:
            break
        parts.append(block)
        left -= len(block)
    return b"".join(parts)


def _parse_chunk(data: bytes, wanted: set[int] | None) -> list[Any]:
    """The records of a chunk's decompressed ``data``: Message, Channel and Schema records, as
    mcap's ``breakup_chunk`` gives them, but messages parsed with one ``struct`` call (the
    library's field-by-field reads cost some 10 µs a record) and, with ``wanted``, only those
    of the wanted channel ids. Each record is cut at its own length, as the spec says.

    Raises
    ------
    ValueError
        A record's header or body runs past the end of the chunk.
    """
    out: list[Any] = []
    off, n = 0, len(data)
    while off < n:
        if off + 9 > n:
            raise ValueError(f"record header at chunk byte {off} runs past the chunk's end")
        op, length = _RECORD.unpack_from(data, off)
        body, off = off + 9, off + 9 + length
        if off > n:
            raise ValueError(f"record at chunk byte {body - 9} runs past the chunk's end")
        if op == _OP_MESSAGE:
            if length < _MESSAGE.size:
                raise ValueError(f"message record at chunk byte {body - 9} is too short")
            cid, seq, log_time, pub_time = _MESSAGE.unpack_from(data, body)
            if wanted is None or cid in wanted:
                out.append(
                    Message(
                        channel_id=cid,
                        sequence=seq,
                        log_time=log_time,
                        publish_time=pub_time,
                        data=data[body + _MESSAGE.size : off],
                    )
                )
        elif op == _OP_CHANNEL:
            out.append(Channel.read(ReadDataStream(io.BytesIO(data[body:off]))))
        elif op == _OP_SCHEMA:
            out.append(Schema.read(ReadDataStream(io.BytesIO(data[body:off]))))
    return out


@dataclass
class SalvageReport:
    """What a salvaging read recovered: messages read, chunks skipped, where it stopped."""

    recovered: int = 0
    expected: int | None = None
    bad_chunks: list[tuple[int, str]] = field(default_factory=list)
    truncated_at: int | None = None
    undecodable: int = 0

    @property
    def lost(self) -> int | None:
        """Messages lost, when the file's statistics tell how many there were."""
        if self.expected is None:
            return None
        return max(self.expected - self.recovered, 0)

    def summary(self) -> str:
        """One line for the user."""
        lost = "an unknown number" if self.lost is None else str(self.lost)
        parts = [f"recovered {self.recovered} messages, lost {lost}"]
        if self.bad_chunks:
            parts.append(f"skipped {len(self.bad_chunks)} damaged chunk(s)")
        if self.truncated_at is not None:
            parts.append(f"file truncated at byte {self.truncated_at}")
        if self.undecodable:
            parts.append(f"{self.undecodable} undecodable message(s) skipped")
        return "; ".join(parts)


class McapFile:
    """One MCAP file: its summary (when intact) and message iteration with offset-aware errors."""

    def __init__(self, path: Path, salvage: bool) -> None:
        self._empty(path, salvage)
        with path.open("rb") as f:
            head = f.read(len(MCAP_MAGIC))
            if head != MCAP_MAGIC:
                raise LogFormatError(
                    "not an MCAP file (bad magic bytes at offset 0)",
                    path,
                    "give a .mcap file or a rosbag2 folder",
                )
            self._read_header(f)
            self._read_summary(f)

    def _empty(self, path: Path, salvage: bool) -> None:
        """The state of a file nothing has been read of yet (subclasses start from it too)."""
        self.path = path
        self.salvage = salvage
        self.size = path.stat().st_size
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunk_indexes: list[Any] = []
        self.stats: Any = None
        self.report = SalvageReport()
        self.indexed = False
        self.profile = ""
        self.library = ""
        self._warned: set[str] = set()  # damage already warned of (a log is read in passes)

    # -- structure ---------------------------------------------------------------------------

    def _read_header(self, f: BinaryIO) -> None:
        f.seek(len(MCAP_MAGIC))
        try:
            rec = next(StreamReader(f, skip_magic=True).records)
            self.profile = getattr(rec, "profile", "")
            self.library = getattr(rec, "library", "")
        except Exception as err:  # any failure here is a damaged file
            # mcap's EndOfFile has an empty message: name the type and where the file ends
            detail = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
            raise LogFormatError(
                f"damaged or truncated header record at byte {MAGIC_SIZE} "
                f"(file ends at byte {self.size}): {detail}",
                self.path,
                "the file is damaged at its start, where --salvage cannot help",
            ) from err

    def _read_summary(self, f: BinaryIO) -> None:
        problem = self._summary_problem(f)
        if problem is None:
            return
        # A damaged summary may have been half loaded (a channel with a flipped id, a chunk
        # index with wrong times): trust none of it; the linear read rebuilds what it can.
        self.schemas, self.channels, self.chunk_indexes = {}, {}, []
        self.stats, self.indexed = None, False
        where = self._find_damage(f)
        if self.salvage:
            log.warning("%s: %s; salvaging by linear read", self.path, problem)
            return
        raise LogFormatError(
            f"{problem}{where}", self.path, "rerun with --salvage to read what is readable"
        )

    def _summary_problem(self, f: BinaryIO) -> str | None:
        """Read the footer and summary; return what is wrong with them, or None."""
        if self.size < 2 * MAGIC_SIZE + _FOOTER_RECORD:
            return f"truncated: only {self.size} bytes"
        f.seek(-MAGIC_SIZE, io.SEEK_END)
        if f.read(MAGIC_SIZE) != MCAP_MAGIC:
            return "truncated or damaged: no MCAP magic at the end of the file"
        f.seek(-(MAGIC_SIZE + _FOOTER_RECORD), io.SEEK_END)
        try:
            footer = next(StreamReader(f, skip_magic=True).records)
            if not isinstance(footer, Footer):
                return "damaged footer record"
            if footer.summary_start == 0:
                return None  # a valid file without summary: read linearly
            if not MAGIC_SIZE <= footer.summary_start < self.size:
                return f"damaged footer (summary offset {footer.summary_start})"
            crc_problem = self._summary_crc_problem(f, footer)
            if crc_problem:
                return crc_problem
            f.seek(footer.summary_start)
            self._load_summary(StreamReader(f, skip_magic=True).records)
        except Exception as err:  # noqa: BLE001 - damaged bytes raise anything
            return f"damaged summary section: {type(err).__name__}: {err}"
        for ci in self.chunk_indexes:
            if not MAGIC_SIZE <= ci.chunk_start_offset < self.size:
                return f"damaged chunk index (chunk offset {ci.chunk_start_offset})"
        self.indexed = bool(self.chunk_indexes)
        return None

    def _summary_crc_problem(self, f: BinaryIO, footer: Footer) -> str | None:
        """Check the footer's summary CRC (when the writer set one; rosbags writes 0).

        The CRC covers the summary section and the footer up to the CRC field. Without this
        check a flipped byte in a chunk index or channel record goes unnoticed (wrong times,
        lost channels), as nothing else protects the summary.
        """
        if footer.summary_crc == 0:
            return None
        end = self.size - MAGIC_SIZE - 4  # the footer's last field is the 4-byte CRC
        f.seek(footer.summary_start)
        crc, left = 0, end - footer.summary_start
        while left > 0:
            block = f.read(min(left, 1 << 20))
            if not block:
                break
            crc, left = zlib.crc32(block, crc), left - len(block)
        if crc != footer.summary_crc:
            return (
                f"damaged summary section (bytes {footer.summary_start} to {end} fail their "
                f"CRC check)"
            )
        return None

    def _load_summary(self, records: Iterable[Any]) -> None:
        for rec in records:
            name = type(rec).__name__
            if name == "Schema":
                self.schemas[rec.id] = rec
            elif name == "Channel":
                self.channels[rec.id] = rec
            elif name == "ChunkIndex":
                self.chunk_indexes.append(rec)
            elif name == "Statistics":
                self.stats = rec
            elif name == "Footer":
                break

    def _find_damage(self, f: BinaryIO) -> str:
        """Walk the record headers from the start; say where the structure breaks."""
        offset = MAGIC_SIZE
        while offset + 9 <= self.size:
            f.seek(offset)
            head = f.read(9)
            op, length = head[0], int.from_bytes(head[1:9], "little")
            end = offset + 9 + length
            if end > self.size:
                self.report.truncated_at = self.size
                return (
                    f" (record at byte {offset} needs {length} bytes, "
                    f"file ends at byte {self.size})"
                )
            if op == _OP_FOOTER:
                if end + MAGIC_SIZE != self.size:  # the closing magic is cut or damaged
                    self.report.truncated_at = self.size
                    return (
                        f" (the footer record at byte {offset} is followed by "
                        f"{self.size - end} bytes, not the {MAGIC_SIZE}-byte closing magic; "
                        f"file ends at byte {self.size})"
                    )
                return f" (the records up to the footer at byte {offset} are intact)"
            offset = end
        self.report.truncated_at = self.size
        if offset == self.size:
            return f" (file ends at byte {offset}, after a complete record, without a footer)"
        return f" (file ends inside a record header at byte {offset})"

    # -- messages ----------------------------------------------------------------------------

    def messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[Channel, Schema | None, Message]]:
        """Messages of ``topics`` with ``start <= log_time < end``, in log-time order."""
        if self.indexed and not self.salvage:
            yield from self._indexed(topics, start, end)
        else:
            yield from self._linear(topics, start, end)

    def _keep(
        self, msg: Message, topics: set[str] | None, start: int | None, end: int | None
    ) -> bool:
        if start is not None and msg.log_time < start:
            return False
        if end is not None and msg.log_time >= end:
            return False
        if topics is None:
            return True
        ch = self.channels.get(msg.channel_id)
        return ch is not None and ch.topic in topics

    def _indexed(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[Channel, Schema | None, Message]]:
        wanted = None
        if topics is not None:
            wanted = {cid for cid, ch in self.channels.items() if ch.topic in topics}
        chunks = [
            ci
            for ci in self.chunk_indexes
            if (
                wanted is None
                or not ci.message_index_offsets
                or wanted & set(ci.message_index_offsets)
            )
            and (start is None or ci.message_end_time >= start)
            and (end is None or ci.message_start_time < end)
        ]
        chunks.sort(key=lambda ci: (ci.message_start_time, ci.chunk_start_offset))
        heap: list[tuple[int, int, Message]] = []
        seq, i = 0, 0
        with self.path.open("rb") as f:
            while i < len(chunks) or heap:
                while i < len(chunks) and (not heap or chunks[i].message_start_time <= heap[0][0]):
                    for rec in self._chunk_records(f, chunks[i].chunk_start_offset, wanted):
                        if isinstance(rec, Message) and self._keep(rec, topics, start, end):
                            heapq.heappush(heap, (rec.log_time, seq, rec))
                            seq += 1
                    i += 1
                if heap:
                    msg = heapq.heappop(heap)[2]
                    ch = self.channels.get(msg.channel_id)
                    if ch is None:  # _keep() drops these for topic reads; a full read gets here
                        raise LogFormatError(
                            f"message at log time {msg.log_time} ns has unknown channel id "
                            f"{msg.channel_id}",
                            self.path,
                            "rerun with --salvage",
                        )
                    yield ch, self._schema(msg.channel_id), msg

    def _chunk_records(self, f: BinaryIO, offset: int, wanted: set[int] | None = None) -> list[Any]:
        """The records of the chunk at ``offset``; with ``wanted``, messages of other channels
        are left out (their bytes are not even copied)."""
        f.seek(offset)
        try:
            head = f.read(9)
            if len(head) < 9 or head[0] != _OP_CHUNK:
                raise ValueError("no chunk record at this offset")
            chunk = Chunk.read(ReadDataStream(f))
            return _parse_chunk(chunk_data(chunk), wanted)
        except ChunkTooLargeError as err:
            raise LogFormatError(
                f"chunk at byte {offset}: {err}",
                self.path,
                "a damaged or hostile file; rerun with --salvage to skip this chunk",
            ) from err
        except Exception as err:  # damaged bytes raise anything
            raise LogFormatError(
                f"damaged chunk at byte {offset}: {type(err).__name__}: {err}",
                self.path,
                "rerun with --salvage to skip damaged chunks",
            ) from err

    def _schema(self, channel_id: int) -> Schema | None:
        ch = self.channels.get(channel_id)
        if ch is None or ch.schema_id == 0:
            return None
        return self.schemas.get(ch.schema_id)

    def _linear(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[Channel, Schema | None, Message]]:
        """Read record by record from the start (unindexed files and salvage)."""
        report = self.report
        report.recovered = 0
        report.bad_chunks = []
        if self.stats is not None:
            report.expected = int(self.stats.message_count)
        with self.path.open("rb") as f:
            offset = MAGIC_SIZE
            while offset + 9 <= self.size:
                f.seek(offset)
                head = f.read(9)
                op, length = head[0], int.from_bytes(head[1:9], "little")
                if offset + 9 + length > self.size:
                    report.truncated_at = self.size
                    self._damaged(f"record at byte {offset} runs past the end of the file")
                    return
                if op in (_OP_FOOTER, _OP_DATA_END):
                    return
                for rec in self._records_at(f, offset, op, length):
                    if isinstance(rec, Schema):
                        self.schemas[rec.id] = rec
                    elif isinstance(rec, Channel):
                        self.channels[rec.id] = rec
                    elif isinstance(rec, Message):
                        report.recovered += 1
                        if self._keep(rec, topics, start, end) and rec.channel_id in self.channels:
                            yield self.channels[rec.channel_id], self._schema(rec.channel_id), rec
                offset += 9 + length
            if offset < self.size:
                report.truncated_at = self.size
                self._damaged(f"file ends inside a record header at byte {offset}")

    def _records_at(self, f: BinaryIO, offset: int, op: int, length: int) -> list[Any]:
        if op not in (_OP_CHUNK, _OP_MESSAGE, _OP_SCHEMA, _OP_CHANNEL):
            return []
        if op == _OP_CHUNK:
            try:
                return self._chunk_records(f, offset)
            except LogFormatError as err:
                report_err = str(err.what)
                if not self.salvage:
                    raise
                self.report.bad_chunks.append((offset, report_err))
                self._warn_once(f"{self.path}: skipping {report_err}")
                return []
        f.seek(offset + 9)
        body = f.read(length)
        try:
            # Exactly one record: draining the reader with list() ran on past the record
            # into the end of the buffer and raised EndOfFile, so every unchunked file failed.
            stream = io.BytesIO(bytes([op]) + length.to_bytes(8, "little") + body)
            return [next(iter(StreamReader(stream, skip_magic=True).records))]
        except Exception as err:  # damaged bytes raise anything
            if not self.salvage:
                detail = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
                raise LogFormatError(
                    f"damaged record at byte {offset}: {detail}", self.path, "rerun with --salvage"
                ) from err
            self.report.bad_chunks.append((offset, str(err)))
            return []

    def _damaged(self, what: str) -> None:
        if not self.salvage:
            raise LogFormatError(f"truncated: {what}", self.path, "rerun with --salvage")
        self._warn_once(f"{self.path}: {what}; stopping there")

    def _warn_once(self, message: str) -> None:
        """Log ``message`` the first time only (a log is read in several passes)."""
        if message not in self._warned:
            self._warned.add(message)
            log.warning("%s", message)

    # -- topics ------------------------------------------------------------------------------

    def topic_counts(self) -> dict[int, int]:
        """Messages per channel id, from the statistics record (empty when there is none)."""
        if self.stats is None:
            return {}
        return dict(self.stats.channel_message_counts)

    def scan_channels(self) -> None:
        """Fill schemas/channels by a linear read when the summary did not give them."""
        if self.channels:
            return
        for _ in self._linear(set(), None, None):
            pass
