"""ROS 1 bags (format V2.0) and rosbag2 sqlite3 storage, read with the ``rosbags`` library.

:class:`RosbagSource` is the container side of a ``.bag`` file, a rosbag2 folder in sqlite3
storage (``metadata.yaml`` + ``.db3`` files) or a lone ``.db3`` file: its topics with types,
counts and message definitions, and its messages as stored (topic, type, log time, bytes) in
log-time order. Nothing is loaded whole: each read opens the bag, streams it (one ROS 1 chunk,
or one sqlite cursor row, at a time) and closes it. Decoding is :mod:`occfuse.io.decode`'s;
:class:`occfuse.io.logs.LogReader` puts the two together, as for MCAP.

What ``rosbags`` cannot read becomes a one-line :class:`~occfuse.errors.LogFormatError` naming
the file and saying what to do (``rosbag reindex`` for an unindexed or truncated bag, ...).
With ``salvage`` a ROS 1 bag is read record by record without its index
(:mod:`occfuse.io.ros1_linear`): unindexed and truncated bags, and bags with damaged chunks,
give what is readable. A sqlite3 database has no such partial read: there ``--salvage`` only
skips undecodable messages.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from occfuse.errors import LogFormatError
from occfuse.io import ros1_linear
from occfuse.io.mcap_container import SalvageReport

log = logging.getLogger(__name__)

ROS1_MAGIC = b"#ROSBAG V"
SQLITE_MAGIC = b"SQLite format 3\x00"
MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Encodings of the messages and of their definitions, as MCAP names them.
ROS1, CDR = "ros1", "cdr"

_REINDEX = "run `rosbag reindex {name}` on a ROS 1 machine"
_NO_SALVAGE = ", or rerun with --salvage to read what is readable"
_RECOVER = (
    "recover it with `sqlite3 {name} .recover | sqlite3 fixed.db3`; "
    "--salvage cannot read a damaged sqlite3 database"
)


def sniff(path: Path) -> str:
    """The container of a file from its first bytes: ``mcap``, ``ros1``, ``sqlite3`` or ``""``."""
    with path.open("rb") as f:
        head = f.read(16)
    if head.startswith(MCAP_MAGIC):
        return "mcap"
    if head.startswith(ROS1_MAGIC):
        return "ros1"
    if head.startswith(SQLITE_MAGIC):
        return "sqlite3"
    return ""


@dataclass(frozen=True)
class BagTopic:
    """One topic of a bag: type, message and definition encodings, count, definition text."""

    topic: str
    msgtype: str
    message_encoding: str
    schema_encoding: str
    count: int
    msgdef: str


class RosbagSource:
    """A ROS 1 bag or rosbag2 sqlite3 bag, opened with rosbags for each read.

    Parameters
    ----------
    path
        The ``.bag`` file, the rosbag2 folder, or a ``.db3`` file.
    kind
        ``ros1`` (a ROS 1 bag) or ``sqlite3`` (a rosbag2 folder or ``.db3`` file).
    files
        The files the bag is made of (for a folder, its ``.db3`` files in order).
    salvage
        Read a ROS 1 bag record by record, without its index (see :attr:`report`).
    """

    def __init__(self, path: Path, kind: str, files: list[Path], salvage: bool = False) -> None:
        self.path = path
        self.kind = kind
        self.files = files
        self.read_count = 0
        self.linear = salvage and kind == ROS1
        self.report = SalvageReport()
        self._conns: dict[int, ros1_linear.Connection] = {}
        if self.linear:
            self._topics = self._linear_topics()
        else:
            with self._open() as reader:
                self._topics = _topics(reader, kind)

    # -- what is in it -----------------------------------------------------------------------

    @property
    def profile(self) -> str:
        """``ros1`` for a ROS 1 bag, ``ros2`` for a rosbag2 bag."""
        return "ros1" if self.kind == ROS1 else "ros2"

    @property
    def library(self) -> str:
        """The container, as ``info`` shows it in place of MCAP's writing library."""
        return "ROS 1 bag V2.0" if self.kind == ROS1 else "rosbag2 sqlite3"

    def topics(self) -> list[BagTopic]:
        """The topics, sorted by name."""
        return list(self._topics)

    @property
    def message_count(self) -> int:
        """Messages in the bag (the sum of the topic counts)."""
        return sum(t.count for t in self._topics)

    # -- messages ----------------------------------------------------------------------------

    def messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """``(topic, type, log time ns, bytes)`` of ``topics`` in ``[start, end)``, in order.

        Raises
        ------
        LogFormatError
            The bag is damaged past its index (a cut chunk, a corrupt database page).
        """
        self.read_count = 0
        if self.linear:
            yield from self._linear_messages(topics, start, end)
            return
        with self._open() as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            if not conns:  # rosbags reads every connection when given none
                return
            it = reader.messages(connections=conns, start=start, stop=end)
            while True:
                try:
                    conn, t, data = next(it)
                except StopIteration:
                    return
                except Exception as err:  # damaged bytes raise anything
                    raise self._damaged(err) from err
                self.read_count += 1
                yield conn.topic, conn.msgtype, t, data

    def _linear_topics(self) -> list[BagTopic]:
        """The topics of a linear read (counts: the messages found). The connections are kept:
        those of the index at the end also name the messages of a chunk whose connection
        records were damaged."""
        conns = self._conns
        counts: dict[int, int] = {}
        for rec in ros1_linear.records(self.path, SalvageReport()):
            if isinstance(rec, ros1_linear.Connection):
                conns.setdefault(rec.id, rec)
            else:
                counts[rec.conn] = counts.get(rec.conn, 0) + 1
        out: dict[str, BagTopic] = {}
        for cid, c in conns.items():
            prev = out.get(c.topic)
            n = counts.get(cid, 0) + (prev.count if prev else 0)
            first = prev or BagTopic(c.topic, c.msgtype, ROS1, "ros1msg", 0, c.msgdef)
            out[c.topic] = BagTopic(first.topic, first.msgtype, ROS1, "ros1msg", n, first.msgdef)
        return [out[k] for k in sorted(out)]

    def _linear_messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Messages read record by record, in file order; what was found goes in the report."""
        report = self.report = SalvageReport()
        conns = self._conns
        for rec in ros1_linear.records(self.path, report):
            if isinstance(rec, ros1_linear.Connection):
                conns.setdefault(rec.id, rec)
                continue
            report.recovered += 1
            c = conns.get(rec.conn)
            if c is None or (topics is not None and c.topic not in topics):
                continue
            if (start is not None and rec.time < start) or (end is not None and rec.time >= end):
                continue
            self.read_count += 1
            yield c.topic, c.msgtype, rec.time, rec.data

    # -- opening -----------------------------------------------------------------------------

    def _open(self) -> Any:
        """An open rosbags reader (a context manager), or a one-line error saying what to do."""
        if self.kind == ROS1:
            from rosbags.rosbag1 import Reader as Reader1

            r1 = Reader1(self.path)
            try:
                r1.open()
            except Exception as err:
                raise self._ros1_open_error(err) from err
            return _Opened(r1)
        from rosbags.rosbag2 import Reader as Reader2

        r2 = Reader2(self.path)
        try:
            r2.open()
        except Exception as err:
            raise self._sqlite_open_error(err) from err
        return _Opened(r2)

    def _ros1_open_error(self, err: Exception) -> LogFormatError:
        text = str(err)
        name = self.path.name
        if "not indexed" in text:
            return LogFormatError(
                "ROS 1 bag is not indexed (its recording was not closed)",
                self.path,
                _REINDEX.format(name=name) + _NO_SALVAGE,
            )
        if "Compression" in text:
            return LogFormatError(
                f"ROS 1 bag: {text.rstrip('.')} (occfuse reads uncompressed, bz2 and lz4 chunks)",
                self.path,
                f"decompress it with `rosbag decompress {name}`",
            )
        if "encryption" in text:
            return LogFormatError(
                f"ROS 1 bag: {text.rstrip('.')}",
                self.path,
                f"decrypt it with `rosbag decrypt {name}`",
            )
        index = _ros1_index_pos(self.path)
        size = self.path.stat().st_size
        if index is not None and index >= size:
            return LogFormatError(
                f"truncated ROS 1 bag: its index at byte {index} is past the end of the file "
                f"({size} bytes)",
                self.path,
                _REINDEX.format(name=name) + _NO_SALVAGE,
            )
        return LogFormatError(
            f"damaged ROS 1 bag: {text.rstrip('.')}",
            self.path,
            _REINDEX.format(name=name) + _NO_SALVAGE,
        )

    def _sqlite_open_error(self, err: Exception) -> LogFormatError:
        text = str(err)
        if "missing tables" in text:
            return LogFormatError(
                "not a rosbag2 database (no messages and topics tables)",
                self._db_named(text),
                "give the folder or .db3 file that `ros2 bag record` wrote",
            )
        db = self._db_named(text)
        if "not a database" in text.lower() or "NotADB" in text:
            return LogFormatError(
                "not an SQLite database",
                db,
                "give the folder or .db3 file that `ros2 bag record` wrote",
            )
        detail = text.split(f"{db}: ", 1)[-1].rstrip(".")
        return LogFormatError(
            f"damaged rosbag2 sqlite3 database: {detail}",
            db,
            _RECOVER.format(name=db.name),
        )

    def _db_named(self, text: str) -> Path:
        """The ``.db3`` file an error of rosbags' names, else the bag."""
        for f in self.files:
            if str(f) in text:
                return f
        return self.path

    def _damaged(self, err: Exception) -> LogFormatError:
        detail = f"{type(err).__name__}: {err}".rstrip(".")
        if self.kind == ROS1:
            return LogFormatError(
                f"damaged ROS 1 bag: a chunk after {self.read_count} messages cannot be read "
                f"({detail})",
                self.path,
                "rerun with --salvage to skip damaged chunks",
            )
        db = self._db_named(str(err))
        return LogFormatError(
            f"damaged rosbag2 sqlite3 database after {self.read_count} messages: {detail}",
            db,
            _RECOVER.format(name=db.name),
        )


class _Opened:
    """An opened rosbags reader as a context manager that closes it (theirs would reopen it)."""

    def __init__(self, reader: Any) -> None:
        self._r = reader

    def __enter__(self) -> Any:
        return self._r

    def __exit__(self, *exc: object) -> None:
        self._r.close()


def _topics(reader: Any, kind: str) -> list[BagTopic]:
    """The topics of an open rosbags reader (connections of one topic summed)."""
    from rosbags.interfaces import MessageDefinitionFormat

    out: dict[str, BagTopic] = {}
    for c in reader.connections:
        if kind == ROS1:
            enc, schema_enc = ROS1, "ros1msg"
        else:
            enc = getattr(c.ext, "serialization_format", CDR)
            schema_enc = {
                MessageDefinitionFormat.MSG: "ros2msg",
                MessageDefinitionFormat.IDL: "ros2idl",
            }.get(c.msgdef.format, "")
        prev = out.get(c.topic)
        count = int(c.msgcount) + (prev.count if prev is not None else 0)
        if prev is not None and prev.msgtype != c.msgtype:
            log.warning("topic %s has several types; reading it as %s", c.topic, prev.msgtype)
        first = prev or BagTopic(c.topic, c.msgtype, enc, schema_enc, 0, c.msgdef.data)
        out[c.topic] = BagTopic(
            first.topic,
            first.msgtype,
            first.message_encoding,
            first.schema_encoding,
            count,
            first.msgdef,
        )
    return [out[k] for k in sorted(out)]


def _ros1_index_pos(path: Path) -> int | None:
    """The ``index_pos`` field of a ROS 1 bag's header record, or None if unreadable."""
    try:
        with path.open("rb") as f:
            f.readline()
            head = f.read(4096)
        n = int.from_bytes(head[:4], "little")
        fields, off = head[4 : 4 + n], 0
        while off + 4 <= len(fields):
            size = int.from_bytes(fields[off : off + 4], "little")
            key, _, value = fields[off + 4 : off + 4 + size].partition(b"=")
            if key == b"index_pos" and len(value) == 8:
                return int.from_bytes(value, "little")
            off += 4 + size
    except OSError:
        return None
    return None
