"""Reading robot logs: MCAP files, rosbag2 folders and ROS 1 bags, streamed, with damage handling.

:class:`LogReader` opens a log, lists its topics, and iterates messages by topic and time window
in log-time order, decoded and normalised into :mod:`occfuse.types`. Memory does not grow with
the log: chunks are read one at a time from the chunk index (only chunks whose time ranges
overlap are held together). The containers are :mod:`occfuse.io.mcap_container`'s (MCAP files,
rosbag2 folders in MCAP storage: records, chunks, CRCs, salvage) and
:mod:`occfuse.io.rosbag_container`'s (ROS 1 bags V2.0, rosbag2 sqlite3 folders and ``.db3``
files, read with rosbags, which also undoes rosbag2's zstd compression of sqlite3 bags) and
:mod:`occfuse.io.rosbag2_zstd`'s (rosbag2's zstd compression of MCAP storage: whole
``.mcap.zstd`` files streamed, or each message); the decoding is :mod:`occfuse.io.decode`'s.

Damage is reported, not hidden: chunk and summary CRCs are checked (where the writer set them),
and a truncated or damaged file raises a one-line :class:`~occfuse.errors.LogFormatError` naming
the file and the byte offset. With ``salvage=True`` the file is read linearly, damaged chunks
are skipped, reading stops at the truncation, and :attr:`LogReader.salvage_report` tells how
many messages were recovered and lost.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Message, Schema

from occfuse.config import yaml_problem
from occfuse.errors import LogFormatError, TopicNotFoundError, UsageError
from occfuse.io import decode as dec
from occfuse.io import rosbag_container as rbc
from occfuse.io.mcap_container import McapFile, SalvageReport
from occfuse.io.rosbag2_zstd import ZstdMcapFile, decompress_message

log = logging.getLogger(__name__)

#: Default topic names per kind (docs/ARCHITECTURE.md); preferred when present.
DEFAULT_TOPICS = {
    dec.LASER: "/scan",
    dec.SONAR: "/sonar",
    dec.IMAGE: "/camera/image/compressed",
    dec.CAMERA_INFO: "/camera/camera_info",
    dec.POSE: "/pose",
    dec.ODOM: "/odom",
    dec.TF: "/tf_static",
}


AVOIDED = {
    dec.POSE: ("goal", "initialpose", "initial_pose", "clicked_point"),  # commands to the robot
    dec.IMAGE: ("depth",),  # a depth camera's images are no colour camera's
}
"""Name parts of topics of a kind that are not taken without being named, while another is."""


def avoided(kind: str, topic: str) -> bool:
    """Whether ``topic`` is one :data:`AVOIDED` leaves out for ``kind`` when not named."""
    return any(part in topic.lower() for part in AVOIDED.get(kind, ()))


@dataclass(frozen=True)
class TopicInfo:
    """What a log holds on one topic. Times are log times in ns; ``count`` may be -1 (unknown)."""

    topic: str
    msgtype: str
    message_encoding: str
    schema_encoding: str
    count: int
    kind: str | None


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: topic, type, log time (ns) and the encoded bytes."""

    topic: str
    msgtype: str
    log_time: int
    publish_time: int
    data: bytes


_REINDEX = "give the metadata.yaml `ros2 bag record` wrote, or rebuild it with `ros2 bag reindex`"


def _message_compressed(path: Path) -> bool:
    """Whether ``path`` is a rosbag2 folder whose messages are each zstd-compressed."""
    try:
        info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return str(info.get("compression_mode") or "").lower() == "message"
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return False


def _open_log(path: Path, salvage: bool) -> list[Path] | rbc.RosbagSource:
    """The MCAP files of a log (the file, or a rosbag2 folder's files in order: ``.mcap``, or
    ``.mcap.zstd`` in rosbag2's file compression), or the rosbags source of a ROS 1 bag, a
    rosbag2 sqlite3 folder or a ``.db3`` file."""
    if not path.exists():
        raise UsageError("no such file or folder", path, "check the path")
    if path.is_file():
        kind = rbc.sniff(path)
        if kind == "ros1":
            _check_ros1_version(path)
            return rbc.RosbagSource(path, rbc.ROS1, [path], salvage)
        if kind == "sqlite3":
            return rbc.RosbagSource(path, "sqlite3", [path])
        if kind == "" and path.name.lower().endswith(".mcap.zstd"):
            return [path]  # one file of a rosbag2 bag in file compression, given by itself
        if kind != "mcap":
            raise _not_a_log(path)
        return [path]
    if not path.is_dir():
        raise LogFormatError(
            "not a log: neither a file nor a folder (a device or FIFO?)",
            path,
            "give an .mcap, .bag or .db3 file or a rosbag2 folder",
        )
    meta_path = path / "metadata.yaml"
    if not meta_path.is_file():
        raise LogFormatError(
            "folder is not a rosbag2 bag (no metadata.yaml)", path, "give an .mcap file or a bag"
        )
    try:
        doc = yaml.safe_load(meta_path.read_text())
        if not isinstance(doc, dict) or not isinstance(
            doc.get("rosbag2_bagfile_information"), dict
        ):
            raise LogFormatError(
                "not a rosbag2 metadata.yaml (no rosbag2_bagfile_information mapping)",
                meta_path,
                _REINDEX,
            )
        info = doc["rosbag2_bagfile_information"]
        storage = info.get("storage_identifier", "")
        names = info.get("relative_file_paths") or []
        compression = info.get("compression_mode") or ""
        fmt = info.get("compression_format") or ""
    except yaml.YAMLError as err:
        raise LogFormatError(
            f"unreadable metadata.yaml: {yaml_problem(err)}", meta_path, _REINDEX
        ) from err
    except (KeyError, TypeError, AttributeError) as err:
        raise LogFormatError(f"unreadable metadata.yaml: {err}", meta_path, _REINDEX) from err
    if storage not in ("mcap", "sqlite3"):
        raise LogFormatError(
            f"rosbag2 storage {storage!r} is not supported, only mcap and sqlite3",
            path,
            "convert it with `ros2 bag convert` or rosbags-convert to MCAP storage",
        )
    # rosbag2's own compression (whole NAME.mcap.zstd / NAME.db3.zstd files, or each
    # message zstd'ed) is read here; MCAP's chunk compression is another thing, read as usual.
    mode = str(compression).lower()
    if mode in ("file", "message") and str(fmt).lower() != "zstd":
        raise LogFormatError(
            f"rosbag2 {mode}-compressed bag in format {fmt!r} is not supported, only zstd",
            path,
            f"decompress it with `ros2 bag decompress` or `ros2 bag convert` to an "
            f"uncompressed {storage} bag",
        )
    ext = "*.mcap" if storage == "mcap" else "*.db3"
    if mode == "file":
        ext += ".zstd"
    files = [path / n for n in names] or sorted(path.glob(ext))
    missing = [f for f in files if not f.is_file()]
    if storage == "sqlite3":
        if missing or not files:
            raise LogFormatError(
                f"bag lists missing file {missing[0] if missing else ext}",
                path,
                "copy the bag's .db3 files into the folder, or give one .db3 file by itself",
            )
        return rbc.RosbagSource(path, "sqlite3", files, salvage)
    if missing or not files:
        raise LogFormatError(f"bag lists missing file {missing[0] if missing else '*.mcap'}", path)
    return files


def _not_a_log(path: Path) -> LogFormatError:
    """The error for a file of none of the containers, worded after its suffix."""
    suffix = path.suffix.lower()
    if suffix == ".zstd":
        return LogFormatError(
            "a zstd-compressed file of a rosbag2 bag, which occfuse reads with the bag",
            path,
            "give the bag's folder, with its metadata.yaml",
        )
    if suffix == ".bag":
        what = "not a ROS 1 bag (no #ROSBAG magic at offset 0)"
    elif suffix == ".db3":
        what = "not a rosbag2 sqlite3 file (no SQLite magic at offset 0)"
    else:
        what = "not an MCAP file (bad magic bytes at offset 0)"
    return LogFormatError(what, path, "give a .mcap file, a rosbag2 folder or a ROS 1 .bag file")


def _check_ros1_version(path: Path) -> None:
    """Only ROS 1 bag format V2.0 is read: name the version of any other."""
    with path.open("rb") as f:
        line = f.readline(32).rstrip(b"\n").decode("ascii", errors="replace")
    version = line.removeprefix("#ROSBAG V")
    if version != "2.0":
        raise LogFormatError(
            f"ROS 1 bag format V{version} is not supported, only V2.0",
            path,
            f"rewrite it as V2.0 on a ROS 1 machine: `rosbag filter {path.name} out.bag True`",
        )


class LogReader:
    """A robot log, read as a stream: an ``.mcap`` file, a rosbag2 folder (MCAP or sqlite3
    storage), a rosbag2 ``.db3`` file or a ROS 1 ``.bag`` (format V2.0).

    Parameters
    ----------
    path
        The log file or rosbag2 folder.
    salvage
        Read damaged files as far as possible instead of raising (see :attr:`salvage_report`).
        A ROS 1 bag is then read record by record without its index; for a sqlite3 bag,
        salvage only skips undecodable messages.

    Examples
    --------
    >>> with LogReader("sample_logs/normal.mcap") as log:          # doctest: +SKIP
    ...     for topic, scan in log.read(log.select_topic("laser")):
    ...         print(scan.stamp_ns, scan.ranges.shape)
    """

    def __init__(self, path: str | os.PathLike[str], salvage: bool = False) -> None:
        self.path = Path(path)
        self.salvage = salvage
        opened = _open_log(self.path, salvage)
        path_is_dir = self.path.is_dir()
        self._bag: rbc.RosbagSource | None = None
        self._files: list[McapFile] = []
        if isinstance(opened, rbc.RosbagSource):
            self._bag = opened
        else:
            self._files = [
                ZstdMcapFile(p, salvage) if p.name.endswith(".zstd") else McapFile(p, salvage)
                for p in opened
            ]
        self._zstd_messages = self._bag is None and path_is_dir and _message_compressed(self.path)
        for f in self._files:
            if not f.channels:
                f.scan_channels()
        self._bag_decoders: dict[str, Any] = {}
        self._bag_undecodable = 0
        self._decoders: dict[tuple[int, int], Any] = {}
        self._cdr: dict[int, dec.CdrDecoder] = {}
        self._bad_schemas: dict[tuple[int, int], str] = {}
        self.undecodable = 0

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    # -- what is in it -----------------------------------------------------------------------

    @property
    def files(self) -> list[Path]:
        """The files read (one for an ``.mcap`` or ``.bag``, several for a split bag)."""
        if self._bag is not None:
            return list(self._bag.files)
        return [f.path for f in self._files]

    @property
    def profile(self) -> str:
        """The MCAP profile of the first file (``ros2`` for ROS 2 logs, ``ros1`` for a ROS 1
        bag)."""
        if self._bag is not None:
            return self._bag.profile
        return self._files[0].profile

    @property
    def library(self) -> str:
        """The library that wrote the first file (for a bag read with rosbags, its container)."""
        if self._bag is not None:
            return self._bag.library
        return self._files[0].library

    def topics(self) -> dict[str, TopicInfo]:
        """Topics by name, with type, encodings, message count (-1 when unknown) and kind."""
        if self._bag is not None:
            return {
                t.topic: TopicInfo(
                    t.topic,
                    t.msgtype,
                    t.message_encoding,
                    t.schema_encoding,
                    t.count,
                    dec.KIND_OF_TYPE.get(t.msgtype),
                )
                for t in self._bag.topics()
            }
        out: dict[str, TopicInfo] = {}
        for f in self._files:
            counts = f.topic_counts()
            for cid, ch in f.channels.items():
                schema = f.schemas.get(ch.schema_id)
                msgtype = dec.normalise_type_name(schema.name) if schema else ""
                enc = schema.encoding if schema else ""
                n = counts.get(cid, -1)
                prev = out.get(ch.topic)
                if prev is not None:
                    n = -1 if -1 in (n, prev.count) else n + prev.count
                out[ch.topic] = TopicInfo(
                    ch.topic, msgtype, ch.message_encoding, enc, n, dec.KIND_OF_TYPE.get(msgtype)
                )
        return dict(sorted(out.items()))

    def select_topic(self, kind: str, name: str | None = None) -> str:
        """The topic to read for ``kind`` (``laser``, ``sonar``, ``image``, ``pose`` ...).

        With ``name``, that topic, which must exist and be of the kind. Without, the default
        name (:data:`DEFAULT_TOPICS`) if present, else the first topic of the kind that is not
        :func:`avoided` (a goal is no robot pose, a depth image no colour image), else the
        first.

        Raises
        ------
        TopicNotFoundError
            Listing the topics of that kind present in the log.
        """
        topics = self.topics()
        of_kind = [t for t, info in topics.items() if info.kind == kind]
        if name is not None:
            if name in of_kind:
                return name
            if name in topics:
                raise TopicNotFoundError(
                    f"topic {name} has type {topics[name].msgtype}, not a {kind} type",
                    self.path,
                    _alternatives(kind, of_kind),
                )
            raise TopicNotFoundError(
                f"topic {name} not found", self.path, _alternatives(kind, of_kind)
            )
        if not of_kind:
            raise TopicNotFoundError(
                f"no {kind} topic in the log",
                self.path,
                f"topics present: {', '.join(topics) or 'none'}",
            )
        default = DEFAULT_TOPICS.get(kind)
        if default in of_kind:
            return default
        preferred = [t for t in of_kind if not avoided(kind, t)]
        return (preferred or of_kind)[0]

    def select_topics(self, kind: str, names: str | Sequence[str] | None = None) -> tuple[str, ...]:
        """The topics to read for a sensor ``kind`` that may publish on several (``laser``,
        ``sonar``: a front and a rear laser, one Range topic per transducer).

        With ``names`` (one or a list), those, each checked as by :meth:`select_topic`. Without,
        the default name (:data:`DEFAULT_TOPICS`) if present, else every topic of the kind.
        """
        if names is not None:
            given = (names,) if isinstance(names, str) else tuple(names)
            return tuple(dict.fromkeys(self.select_topic(kind, n) for n in given))
        first = self.select_topic(kind, None)  # raises when there is none
        if first == DEFAULT_TOPICS.get(kind):
            return (first,)
        return tuple(t for t, info in self.topics().items() if info.kind == kind)

    # -- messages ----------------------------------------------------------------------------

    def raw_messages(
        self,
        topics: Iterable[str] | str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[RawMessage]:
        """Messages as stored, for ``topics`` and ``start_ns <= log_time < end_ns``, in order."""
        if self._bag is not None:
            for topic, msgtype, t, data in self._bag.messages(_wanted(topics), start_ns, end_ns):
                yield RawMessage(topic, msgtype, t, t, data)
            return
        for _f, ch, schema, msg in self._iter(topics, start_ns, end_ns):
            name = dec.normalise_type_name(schema.name) if schema else ""
            yield RawMessage(ch.topic, name, msg.log_time, msg.publish_time, msg.data)

    def read(
        self,
        topics: Iterable[str] | str | None = None,
        start_ns: int | None = None,
        end_ns: int | None = None,
    ) -> Iterator[tuple[str, Any]]:
        """Decoded, normalised messages as ``(topic, value)`` in log-time order.

        Values are :mod:`occfuse.types` objects for the known types (a list of
        :class:`~occfuse.types.Transform` for TF messages) and the decoded message otherwise.
        A file without a chunk index, and any MCAP file or ROS 1 bag read with ``salvage``, is
        read linearly: its messages come in file order, which recorders write in log-time order.
        """
        if self._bag is not None:
            yield from self._read_bag(topics, start_ns, end_ns)
            return
        for fi, ch, schema, msg in self._iter(topics, start_ns, end_ns):
            try:
                yield ch.topic, self._decode(fi, ch, schema, msg)
            except LogFormatError:
                raise
            except Exception as err:  # damaged data raises anything
                if not self.salvage:
                    path = str(self._files[fi].path)
                    raise dec.decode_error(path, ch.topic, msg.log_time, err) from err
                self.undecodable += 1
                self._files[fi].report.undecodable += 1

    def _read_bag(
        self, topics: Iterable[str] | str | None, start: int | None, end: int | None
    ) -> Iterator[tuple[str, Any]]:
        assert self._bag is not None
        encodings = {t.topic: t.message_encoding for t in self._bag.topics()}
        for topic, msgtype, t, data in self._bag.messages(_wanted(topics), start, end):
            try:
                value = self._bag_decoder(encodings[topic]).decode(msgtype, data)
                norm = dec.NORMALISERS.get(msgtype)
                yield topic, norm(value, t, topic) if norm else value
            except LogFormatError:
                raise
            except Exception as err:  # damaged data raises anything
                if not self.salvage:
                    raise dec.decode_error(str(self.path), topic, t, err) from err
                self._bag_undecodable += 1

    def _bag_decoder(self, encoding: str) -> Any:
        """The decoder of a bag's ``ros1`` or ``cdr`` messages, with the bag's definitions."""
        decoder = self._bag_decoders.get(encoding)
        if decoder is not None:
            return decoder
        assert self._bag is not None
        if encoding not in (rbc.ROS1, rbc.CDR):
            raise LogFormatError(
                f"message encoding {encoding!r} is not supported",
                self.path,
                "occfuse reads ROS 1 bags and rosbag2 bags of ROS 2 CDR",
            )
        ros1 = dec.Ros1Decoder() if encoding == rbc.ROS1 else None
        cdr = dec.CdrDecoder() if ros1 is None else None
        for t in self._bag.topics():
            if t.message_encoding != encoding or not t.msgdef:
                continue
            try:
                if ros1 is not None:
                    ros1.add_schema(t.msgtype, t.msgdef)
                elif cdr is not None:
                    cdr.add_schema(t.msgtype, t.schema_encoding, t.msgdef.encode())
            except Exception as err:  # noqa: BLE001 - damaged definition text
                # the type falls back to rosbags' built-in definitions; a mismatch then
                # fails as a decode error naming the topic
                log.warning(
                    "%s: the definition of %s cannot be parsed (%s)", self.path, t.msgtype, err
                )
        decoder = ros1 if ros1 is not None else cdr
        self._bag_decoders[encoding] = decoder
        return decoder

    def _iter(
        self, topics: Iterable[str] | str | None, start: int | None, end: int | None
    ) -> Iterator[tuple[int, Channel, Schema | None, Message]]:
        wanted = _wanted(topics)
        for fi, f in enumerate(self._files):
            for ch, schema, msg in f.messages(wanted, start, end):
                if self._zstd_messages:
                    try:
                        msg = replace(msg, data=decompress_message(msg.data))
                    except ValueError as err:
                        if not self.salvage:
                            raise LogFormatError(
                                f"topic {ch.topic}, log time {msg.log_time} ns: {err}",
                                f.path,
                                "rerun with --salvage to skip damaged messages",
                            ) from err
                        self.undecodable += 1
                        f.report.undecodable += 1
                        continue
                yield fi, ch, schema, msg

    def _decode(self, fi: int, ch: Channel, schema: Schema | None, msg: Message) -> Any:
        key = (fi, ch.id)
        decoder = self._decoders.get(key)
        if decoder is None:
            decoder = self._decoders[key] = self._make_decoder(fi, ch, schema)
        typename = dec.normalise_type_name(schema.name) if schema else ""
        value = decoder.decode(typename, msg.data)
        norm = dec.NORMALISERS.get(typename)
        return norm(value, msg.log_time, ch.topic) if norm else value

    def _make_decoder(self, fi: int, ch: Channel, schema: Schema | None) -> Any:
        enc = ch.message_encoding
        if enc == "cdr":
            cdr = self._cdr.get(fi)
            if cdr is None:
                cdr = self._cdr[fi] = dec.CdrDecoder()
                for s in self._files[fi].schemas.values():
                    if s.encoding in ("ros2msg", "ros2idl", "omgidl"):
                        try:
                            cdr.add_schema(s.name, s.encoding, s.data)
                        except Exception as err:  # noqa: BLE001 - damaged schema text
                            # only this schema's channels fail, with their own topic named
                            self._bad_schemas[(fi, s.id)] = f"{type(err).__name__}: {err}"
            bad = self._bad_schemas.get((fi, ch.schema_id))
            if bad is not None:
                name = schema.name if schema else "?"
                raise ValueError(f"its schema {name} cannot be parsed ({bad})")
            return cdr
        if enc == "protobuf" and schema is not None:
            return dec.ProtobufDecoder(schema.name, schema.data)
        if enc == "json":
            return dec.JsonDecoder()
        raise LogFormatError(
            f"topic {ch.topic}: message encoding {enc!r} is not supported",
            self._files[fi].path,
            "occfuse reads ROS 2 CDR, Foxglove protobuf and JSON",
        )

    # -- salvage -----------------------------------------------------------------------------

    @property
    def salvage_report(self) -> SalvageReport:
        """What the last full read recovered (summed over the files)."""
        if self._bag is not None:
            if self._bag.linear:
                report = self._bag.report
                report.undecodable = self._bag_undecodable
                return report
            return SalvageReport(
                recovered=self._bag.read_count,
                expected=self._bag.message_count,
                undecodable=self._bag_undecodable,
            )
        total = SalvageReport()
        expected = 0
        for f in self._files:
            r = f.report
            total.recovered += r.recovered
            total.bad_chunks += r.bad_chunks
            total.undecodable += r.undecodable
            if r.truncated_at is not None:
                total.truncated_at = r.truncated_at
            expected = -1 if r.expected is None or expected < 0 else expected + r.expected
        total.expected = None if expected < 0 else expected
        return total


def _wanted(topics: Iterable[str] | str | None) -> set[str] | None:
    return {topics} if isinstance(topics, str) else (None if topics is None else set(topics))


def _alternatives(kind: str, of_kind: list[str]) -> str:
    if of_kind:
        return f"{kind} topics in the log: {', '.join(of_kind)}"
    return f"the log has no {kind} topic"
