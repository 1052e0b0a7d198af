"""ROS 1 bags (format V2.0) and rosbag2 sqlite3 storage: the container side of LogReader.

:class:`RosbagSource` is a ``.bag`` file, a rosbag2 folder in sqlite3 storage
(``metadata.yaml`` + ``.db3`` files) or a lone ``.db3`` file: its topics with types, counts and
message definitions, and its messages as stored (topic, type, log time, bytes) in log-time
order, streamed. A ROS 1 bag is read from its index chunk by chunk (:mod:`occfuse.io.ros1_bag`;
rosbags' reader would keep an index entry per message), a sqlite3 bag with rosbags' rosbag2
reader, opened for each read (one cursor row at a time). rosbags also undoes rosbag2's zstd
compression: each message's, or a whole ``NAME.db3.zstd`` file's, which it decompresses into
a temporary folder of the system's temp dir, removed when the reader closes (also on errors
and on Ctrl-C or SIGTERM, which raise). Decoding is
:mod:`occfuse.io.decode`'s (rosbags' deserialisers); :class:`occfuse.io.logs.LogReader` puts
the two together, as for MCAP.

What cannot be read becomes a one-line :class:`~occfuse.errors.LogFormatError` naming the file
and saying what to do (``rosbag reindex`` for an unindexed or truncated bag, ...). With
``salvage`` a ROS 1 bag is read record by record without its index: unindexed and truncated
bags, and bags with damaged chunks, give what is readable. A sqlite3 database has no such
partial read: there ``--salvage`` only skips undecodable messages.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from occfuse.errors import LogFormatError
from occfuse.io import ros1_bag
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
    """A ROS 1 bag or rosbag2 sqlite3 bag, streamed.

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
        self.salvage = salvage
        self.linear = salvage and kind == ROS1
        self.report = SalvageReport()
        self._conns: dict[int, ros1_bag.Connection] = {}
        self._warned = False
        self._index: ros1_bag.Ros1Index | None = None
        if self.linear:
            self._topics = self._linear_topics()
        elif kind == ROS1:
            self._index = self._ros1_index()
            self._conns = dict(self._index.connections)
            self._topics = _ros1_topics(self._conns, self._index.counts())
        else:
            with self._open() as reader:
                self._topics = _topics(reader)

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
        elif self._index is not None:
            yield from self._indexed_messages(self._index, topics, start, end)
        else:
            yield from self._sqlite_messages(topics, start, end)

    def _indexed_messages(
        self, index: ros1_bag.Ros1Index, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        wanted = {cid for cid, c in self._conns.items() if topics is None or c.topic in topics}
        it = ros1_bag.indexed_messages(index, wanted, start, end)
        while True:
            try:
                rec = next(it)
            except StopIteration:
                return
            except ros1_bag.CompressionError as err:
                raise self._compression_error(err) from err
            except ros1_bag.ChunkError as err:
                raise LogFormatError(
                    f"damaged ROS 1 bag: the chunk at byte {err.pos} cannot be read ({err})",
                    self.path,
                    "rerun with --salvage to skip damaged chunks",
                ) from err
            c = self._conns[rec.conn]
            self.read_count += 1
            yield c.topic, c.msgtype, rec.time, rec.data

    def _sqlite_messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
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
                    if _is_zstd_error(err):
                        damaged = self._zstd_damaged(err, "message")
                        if not self.salvage:
                            raise damaged from err
                        log.warning("%s; stopping there", damaged)
                        return
                    raise self._damaged(err) from err
                self.read_count += 1
                yield conn.topic, conn.msgtype, t, data

    def _linear_topics(self) -> list[BagTopic]:
        """The topics of a linear read (counts: the messages found). The connections are kept:
        those of the index at the end also name the messages of a chunk whose connection
        records were damaged."""
        counts: dict[int, int] = {}
        for rec in ros1_bag.records(self.path, SalvageReport(), warn=False):
            if isinstance(rec, ros1_bag.Connection):
                self._conns.setdefault(rec.id, rec)
            else:
                counts[rec.conn] = counts.get(rec.conn, 0) + 1
        return _ros1_topics(self._conns, counts)

    def _linear_messages(
        self, topics: set[str] | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, str, int, bytes]]:
        """Messages read record by record, in file order; what was found goes in the report."""
        report = self.report = SalvageReport(expected=self._indexed_count())
        conns = self._conns
        warn, self._warned = not self._warned, True  # the damage is logged on the first pass
        for rec in ros1_bag.records(self.path, report, warn):
            if isinstance(rec, ros1_bag.Connection):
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

    def _indexed_count(self) -> int | None:
        """The messages the bag's index counts, when it is readable (for the salvage report)."""
        try:
            return sum(ros1_bag.Ros1Index(self.path).counts().values())
        except (ValueError, OSError):
            return None

    # -- opening -----------------------------------------------------------------------------

    def _ros1_index(self) -> ros1_bag.Ros1Index:
        """The bag's index, or a one-line error saying what to do."""
        name = self.path.name
        try:
            return ros1_bag.Ros1Index(self.path)
        except ros1_bag.BagIndexError as err:
            what = {
                "unindexed": "ROS 1 bag is not indexed (its recording was not closed)",
                "truncated": f"truncated ROS 1 bag: {err}",
            }.get(err.reason, f"damaged ROS 1 bag: {err}")
            raise LogFormatError(what, self.path, _REINDEX.format(name=name) + _NO_SALVAGE) from err
        except ValueError as err:  # encryption
            raise LogFormatError(
                f"ROS 1 bag: {err}", self.path, f"decrypt it with `rosbag decrypt {name}`"
            ) from err

    def _compression_error(self, err: Exception) -> LogFormatError:
        return LogFormatError(
            f"ROS 1 bag: {err} (occfuse reads uncompressed, bz2 and lz4 chunks)",
            self.path,
            f"decompress it with `rosbag decompress {self.path.name}`",
        )

    def _open(self) -> Any:
        """An open rosbags rosbag2 reader (a context manager), or a one-line error."""
        from rosbags.rosbag2 import Reader as Reader2

        r2 = Reader2(self.path)
        try:
            r2.open()
        except Exception as err:
            raise self._sqlite_open_error(err) from err
        return _Opened(r2)

    def _sqlite_open_error(self, err: Exception) -> LogFormatError:
        text = str(err)
        if _is_zstd_error(err):
            return self._zstd_damaged(err, "file")
        if "missing tables" in text:
            return LogFormatError(
                "not a rosbag2 database (no messages and topics tables)",
                self._db_named(text),
                "give the folder or .db3 file that `ros2 bag record` wrote",
            )
        meta = self.path / "metadata.yaml"
        version = re.search(r"[Vv]ersion (\S+) not supported", text)
        if version:
            return LogFormatError(
                f"rosbag2 metadata version {version.group(1)} is newer than the rosbags "
                "library reads",
                meta,
                "update rosbags (pip install -U rosbags), or convert the bag with "
                "`ros2 bag convert`",
            )
        if "metadata key is missing" in text:
            key = re.search(r"KeyError\('([^']*)'\)", text)
            return LogFormatError(
                f"metadata.yaml lacks the key {key.group(1) if key else '(unknown)'!r}",
                meta,
                "rebuild it with `ros2 bag reindex`",
            )
        if "database files are missing" in text:
            return LogFormatError(
                f"metadata.yaml lists files that are not in the bag folder: "
                f"{text.split('missing:', 1)[-1].strip()}",
                meta,
                "copy the whole bag folder, or rebuild metadata.yaml with `ros2 bag reindex`",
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

    def _zstd_damaged(self, err: Exception, what: str) -> LogFormatError:
        """The error for zstd data that cannot be decompressed (rosbag2's compression)."""
        zstd = [f for f in self.files if f.name.endswith(".zstd")]
        files = zstd or self.files
        where = files[0] if len(files) == 1 else self._db_named(str(err))
        after = f" after {self.read_count} messages" if what == "message" else ""
        return LogFormatError(
            f"damaged zstd-compressed {what}{after}: {type(err).__name__}: {err}".rstrip("."),
            where,
            "copy the bag again from the robot"
            + (", or rerun with --salvage to read the messages before it" if after else ""),
        )

    def _db_named(self, text: str) -> Path:
        """The ``.db3`` file an error of rosbags' names, else the bag."""
        for f in self.files:
            if str(f) in text:
                return f
        return self.files[0] if len(self.files) == 1 else self.path

    def _damaged(self, err: Exception) -> LogFormatError:
        detail = f"{type(err).__name__}: {err}".rstrip(".")
        db = self._db_named(str(err))
        return LogFormatError(
            f"damaged rosbag2 sqlite3 database after {self.read_count} messages: {detail}",
            db,
            _RECOVER.format(name=db.name),
        )


def _is_zstd_error(err: BaseException) -> bool:
    """Whether rosbags failed to decompress rosbag2's zstd (damaged or cut data)."""
    return type(err).__name__ == "ZstdError" or isinstance(err, EOFError)


class _Opened:
    """An opened rosbags reader as a context manager that closes it (theirs would reopen it)."""

    def __init__(self, reader: Any) -> None:
        self._r = reader

    def __enter__(self) -> Any:
        return self._r

    def __exit__(self, *exc: object) -> None:
        self._r.close()


def _topics(reader: Any) -> list[BagTopic]:
    """The topics of an open rosbags rosbag2 reader (connections of one topic summed)."""
    from rosbags.interfaces import MessageDefinitionFormat

    formats = {MessageDefinitionFormat.MSG: "ros2msg", MessageDefinitionFormat.IDL: "ros2idl"}
    return _merge(
        BagTopic(
            c.topic,
            c.msgtype,
            getattr(c.ext, "serialization_format", CDR),
            formats.get(c.msgdef.format, ""),
            int(c.msgcount),
            c.msgdef.data,
        )
        for c in reader.connections
    )


def _ros1_topics(conns: dict[int, ros1_bag.Connection], counts: dict[int, int]) -> list[BagTopic]:
    """The topics of a ROS 1 bag's connections, with the message counts per connection id."""
    return _merge(
        BagTopic(c.topic, c.msgtype, ROS1, "ros1msg", counts.get(cid, 0), c.msgdef)
        for cid, c in conns.items()
    )


def _merge(topics: Iterable[BagTopic]) -> list[BagTopic]:
    """One entry per topic (several connections, e.g. publishers, summed), sorted by name."""
    out: dict[str, BagTopic] = {}
    for t in topics:
        prev = out.get(t.topic)
        if prev is None:
            out[t.topic] = t
            continue
        if prev.msgtype != t.msgtype:
            log.warning("topic %s has several types; reading it as %s", t.topic, prev.msgtype)
        out[t.topic] = replace(prev, count=prev.count + t.count)
    return [out[k] for k in sorted(out)]
