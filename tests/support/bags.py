"""Writing ROS 1 bags and rosbag2 sqlite3 folders with rosbags' own writers, for tests."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from tests.support.logs import CINFO_T, TF_T, Item, humble_store, ros_message, write_with_occfuse


def ros1_store() -> Any:
    """rosbags' Noetic store plus the TF types (which it does not hold)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    for name in (TF_T, "tf/msg/tfMessage"):
        store.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", name))
    return store


def ros1_mk(store: Any, tf_type: str = TF_T) -> Any:
    """A message factory for ``ros_message`` making ROS 1 objects (Header.seq, CameraInfo's K)."""
    seq = [0]

    def mk(msgtype: str, **kw: Any) -> Any:
        if msgtype == "std_msgs/msg/Header":
            seq[0] += 1
            kw = {"seq": seq[0], **kw}
        elif msgtype == CINFO_T:
            kw = {k.upper() if k in ("d", "k", "r", "p") else k: v for k, v in kw.items()}
        elif msgtype == TF_T:
            msgtype = tf_type
        return store.types[msgtype](**_no_none(kw))

    return mk


def cdr_mk(store: Any) -> Any:
    """``rosbags_mk`` that also takes a scan without intensities (as decoded from a log)."""
    return lambda msgtype, **kw: store.types[msgtype](**_no_none(kw))


def _no_none(kw: dict[str, Any]) -> dict[str, Any]:
    if kw.get("intensities", 0) is None:
        kw = {**kw, "intensities": np.zeros(0, np.float32)}
    return kw


def write_ros1(
    path: Path,
    items: Iterable[Item],
    compression: str | None = None,
    tf_type: str = TF_T,
    chunk_bytes: int = 1 << 20,
) -> Path:
    """``items`` as a ROS 1 bag (V2.0), ``/tf_static`` latched, TF as ``tf_type``."""
    from rosbags.rosbag1 import Writer

    store = ros1_store()
    mk = ros1_mk(store, tf_type)
    w = Writer(path)
    w.chunk_threshold = chunk_bytes
    if compression:
        w.set_compression(Writer.CompressionFormat[compression.upper()])
    conns: dict[str, Any] = {}
    with w:
        for it in items:
            msgtype = tf_type if it.msgtype == TF_T else it.msgtype
            if it.topic not in conns:
                latching = 1 if "tf_static" in it.topic else None
                conns[it.topic] = w.add_connection(
                    it.topic, msgtype, typestore=store, latching=latching
                )
            w.write(
                conns[it.topic], it.log_time, store.serialize_ros1(ros_message(mk, it), msgtype)
            )
    return path


def write_sqlite3(folder: Path, items: Iterable[Item]) -> Path:
    """``items`` as a rosbag2 folder in sqlite3 storage."""
    return write_rosbag2(folder, items, "sqlite3")


def write_rosbag2(
    folder: Path, items: Iterable[Item], storage: str, mode: str | None = None
) -> Path:
    """``items`` as a rosbag2 folder in ``storage`` (``mcap`` or ``sqlite3``), with rosbag2's
    zstd compression by ``mode`` (``file`` or ``message``) or none."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    store = humble_store()
    mk = cdr_mk(store)
    w = Writer(folder, version=9, storage_plugin=StoragePlugin[storage.upper()])
    if mode is not None:
        w.set_compression(CompressionMode[mode.upper()], CompressionFormat.ZSTD)
    conns: dict[str, Any] = {}
    with w:
        for it in items:
            if it.topic not in conns:
                conns[it.topic] = w.add_connection(it.topic, it.msgtype, typestore=store)
            w.write(
                conns[it.topic], it.log_time, store.serialize_cdr(ros_message(mk, it), it.msgtype)
            )
    return folder


def write_as(fmt: str, tmp_path: Path, items: list[Item]) -> Path:
    """``items`` as ``mcap``, ``ros1``, ``sqlite3`` (a folder) or ``db3`` (its lone file)."""
    if fmt == "mcap":
        return write_with_occfuse(tmp_path / "log.mcap", items)
    if fmt == "ros1":
        return write_ros1(tmp_path / "log.bag", items)
    folder = write_sqlite3(tmp_path / "sqlbag", items)
    return folder if fmt == "sqlite3" else folder / "sqlbag.db3"
