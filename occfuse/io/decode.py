"""Message decoding: raw MCAP message bytes to occfuse's value types.

Four encodings are understood: ROS 2 CDR (``ros2msg``/``ros2idl`` schemas, decoded with
rosbags from the definitions embedded in the file), ROS 1 (the message definitions a ROS 1 bag
stores with each connection), Foxglove protobuf (a ``FileDescriptorSet`` schema) and Foxglove
JSON. Each decoded message is then normalised by its type name
(``sensor_msgs/msg/LaserScan`` or ``foxglove.LaserScan`` ...) into a small frozen value type of
:mod:`occfuse.types`, with stamps in integer nanoseconds and SI units.
"""

from __future__ import annotations

import base64
import json
import logging
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np

from occfuse.errors import DecodeError
from occfuse.types import (
    CameraInfo,
    Image,
    LaserScan,
    PoseStamped,
    RangeReading,
    Transform,
    frame_name,
    quaternion_yaw,
)

log = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------------
# Kinds of message and the type names that carry them.

LASER, SONAR, IMAGE, CAMERA_INFO, POSE, TF = "laser", "sonar", "image", "camera_info", "pose", "tf"
ODOM = "odom"  # nav_msgs/Odometry: poses too, but only plain odometry (it drifts)

KIND_OF_TYPE: dict[str, str] = {
    "sensor_msgs/msg/LaserScan": LASER,
    "foxglove.LaserScan": LASER,
    "sensor_msgs/msg/Range": SONAR,
    "sensor_msgs/msg/CompressedImage": IMAGE,
    "sensor_msgs/msg/Image": IMAGE,
    "foxglove.CompressedImage": IMAGE,
    "foxglove.RawImage": IMAGE,
    "sensor_msgs/msg/CameraInfo": CAMERA_INFO,
    "foxglove.CameraCalibration": CAMERA_INFO,
    "geometry_msgs/msg/PoseStamped": POSE,
    "geometry_msgs/msg/PoseWithCovarianceStamped": POSE,
    "nav_msgs/msg/Odometry": ODOM,
    "foxglove.PoseInFrame": POSE,
    "tf2_msgs/msg/TFMessage": TF,
    "tf/msg/tfMessage": TF,  # ROS 1's older TF type, the same layout
    "foxglove.FrameTransform": TF,
    "foxglove.FrameTransforms": TF,
}

# Types whose CDR form starts with a std_msgs/Header: their frame id can be read without a decode.
_HEADER_FIRST = {
    name
    for name in KIND_OF_TYPE
    if "/msg/" in name and name not in ("tf2_msgs/msg/TFMessage", "tf/msg/tfMessage")
}


def normalise_type_name(name: str) -> str:
    """A ROS type name in ROS 2 form: ``pkg/Name`` and ``pkg::msg::Name`` to ``pkg/msg/Name``."""
    name = name.replace("::", "/")
    parts = name.split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return name


# ---------------------------------------------------------------------------------------------
# Raw decoders, one per channel.


class CdrDecoder:
    """Decodes ROS 2 CDR with rosbags, from the schemas embedded in one file.

    Falls back to rosbags' built-in ROS 2 Humble definitions for a type the file does not
    define (a channel without schema).
    """

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._store = get_typestore(Stores.EMPTY)
        self._builtin: Any = None  # Humble's definitions, loaded when a type needs them
        self._known: set[str] = set()

    def add_schema(self, name: str, encoding: str, data: bytes) -> None:
        """Register a ``ros2msg``/``ros2idl`` schema (a concatenated definition text)."""
        from rosbags.typesys import get_types_from_idl, get_types_from_msg

        text = data.decode("utf-8")
        typename = normalise_type_name(name)
        if encoding == "ros2msg":
            types = get_types_from_msg(text, typename)
        else:
            types = {}
            sep = "=" * 80 + "\n"
            for part in text.split(sep) if text.startswith(sep) else [text]:
                if part.startswith("IDL: "):
                    part = part.split("\n", 1)[1]
                # rosbag2 embeds whole rosidl .idl files, whose `#include` lines rosbags'
                # parser rejects; the included types are embedded as their own sections.
                part = "\n".join(ln for ln in part.splitlines() if not ln.lstrip().startswith("#"))
                if part.strip():
                    types.update(get_types_from_idl(part))
        new = {k: v for k, v in types.items() if k not in self._known}
        self._store.register(new)
        self._known.update(new)

    def decode(self, typename: str, data: bytes | memoryview) -> Any:
        """Decode one message of ``typename``."""
        if typename in self._known:
            return self._store.deserialize_cdr(data, typename)
        if self._builtin is None:
            from rosbags.typesys import Stores, get_typestore

            self._builtin = get_typestore(Stores.ROS2_HUMBLE)
        return self._builtin.deserialize_cdr(data, typename)


class Ros1Decoder:
    """Decodes ROS 1 messages with rosbags, from the definitions stored in a ROS 1 bag.

    Falls back to rosbags' built-in ROS 1 Noetic definitions for a type the bag does not
    define. Decoded messages have the ROS 2 field layout of rosbags (``header.stamp.sec`` and
    ``.nanosec``, plus the ROS 1 header's ``seq``), so the ``_ros_*`` normalisers take them.
    """

    def __init__(self) -> None:
        from rosbags.typesys import Stores, get_typestore

        self._store = get_typestore(Stores.EMPTY)
        self._builtin: Any = None  # Noetic's definitions, loaded when a type needs them
        self._known: set[str] = set()

    def add_schema(self, name: str, text: str) -> None:
        """Register a connection's ``message_definition`` (the type and its dependencies)."""
        from rosbags.typesys import get_types_from_msg

        types = get_types_from_msg(text, normalise_type_name(name))
        new = {k: v for k, v in types.items() if k not in self._known}
        self._store.register(new)
        self._known.update(new)

    def decode(self, typename: str, data: bytes | memoryview) -> Any:
        """Decode one message of ``typename``."""
        if typename in self._known:
            return self._store.deserialize_ros1(data, typename)
        if self._builtin is None:
            from rosbags.typesys import Stores, get_typestore

            self._builtin = get_typestore(Stores.ROS1_NOETIC)
        return self._builtin.deserialize_ros1(data, typename)


class ProtobufDecoder:
    """Decodes protobuf messages from a ``FileDescriptorSet`` schema (Foxglove's protobuf)."""

    def __init__(self, name: str, data: bytes) -> None:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

        fds = descriptor_pb2.FileDescriptorSet.FromString(data)
        pool = descriptor_pool.DescriptorPool()
        for file in fds.file:
            pool.Add(file)
        desc = pool.FindMessageTypeByName(name)
        get_class = getattr(message_factory, "GetMessageClass", None)  # protobuf >= 4.21
        if get_class is not None:
            self._cls = get_class(desc)
        else:  # pragma: no cover - older protobuf
            self._cls = message_factory.MessageFactory(pool).GetPrototype(desc)

    def decode(self, typename: str, data: bytes | memoryview) -> dict[str, Any]:
        """Decode one message to a plain dict (see :func:`protobuf_to_dict`)."""
        return protobuf_to_dict(self._cls.FromString(bytes(data)))


def protobuf_to_dict(msg: Any) -> dict[str, Any]:
    """A protobuf message as a dict with Foxglove JSON's shapes.

    Timestamps become ``{"sec", "nsec"}``, repeated scalars numpy arrays, bytes stay bytes.
    Fields at their default value are absent (proto3), as in Foxglove JSON.
    """
    out: dict[str, Any] = {}
    for fd, value in msg.ListFields():
        out[fd.name] = _pb_value(fd, value)
    return out


def _pb_value(fd: Any, value: Any) -> Any:
    if fd.message_type is not None:
        conv = _pb_timestamp if fd.message_type.full_name in _PB_TIME else protobuf_to_dict
        if _is_repeated(fd):
            return [conv(v) for v in value]
        return conv(value)
    if _is_repeated(fd):
        return np.asarray(list(value))
    return value


def _is_repeated(fd: Any) -> bool:
    label = getattr(fd, "is_repeated", None)
    if label is not None:
        return bool(label)
    return bool(fd.label == fd.LABEL_REPEATED)


_PB_TIME = {"google.protobuf.Timestamp", "google.protobuf.Duration"}


def _pb_timestamp(value: Any) -> dict[str, int]:
    return {"sec": int(value.seconds), "nsec": int(value.nanos)}


class JsonDecoder:
    """Decodes JSON-encoded messages (Foxglove JSON) to dicts."""

    def decode(self, typename: str, data: bytes | memoryview) -> Any:
        """Decode one message."""
        return json.loads(bytes(data))


# ---------------------------------------------------------------------------------------------
# Normalisers: decoded message -> value type.


def _stamp_ros(header: Any, log_time_ns: int) -> int:
    ns = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return ns if ns > 0 else log_time_ns


def _stamp_fox(msg: Mapping[str, Any], log_time_ns: int) -> int:
    ts = msg.get("timestamp") or {}
    ns = int(ts.get("sec", 0)) * 1_000_000_000 + int(ts.get("nsec", 0))
    return ns if ns > 0 else log_time_ns


def _bytes(value: Any) -> bytes:
    if isinstance(value, str):
        return base64.b64decode(value)
    if isinstance(value, np.ndarray):
        return value.tobytes()
    return bytes(value)


def _xyz(d: Mapping[str, Any] | None) -> tuple[float, float, float]:
    d = d or {}
    return (float(d.get("x", 0.0)), float(d.get("y", 0.0)), float(d.get("z", 0.0)))


def _quat(d: Mapping[str, Any] | None) -> tuple[float, float, float, float]:
    d = d or {}
    w = d.get("w", 1.0 if not d else 0.0)
    return (float(d.get("x", 0.0)), float(d.get("y", 0.0)), float(d.get("z", 0.0)), float(w))


def _ros_xyz(v: Any) -> tuple[float, float, float]:
    return (float(v.x), float(v.y), float(v.z))


def _ros_quat(q: Any) -> tuple[float, float, float, float]:
    return (float(q.x), float(q.y), float(q.z), float(q.w))


def _ros_laser(m: Any, t: int, topic: str) -> LaserScan:
    ranges = np.asarray(m.ranges, dtype=np.float32)
    intens = np.asarray(m.intensities, dtype=np.float32) if len(m.intensities) else None
    return LaserScan(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        float(m.angle_min),
        float(m.angle_increment),
        float(m.range_min),
        float(m.range_max),
        ranges,
        intens,
    )


def _fox_laser(m: Mapping[str, Any], t: int, topic: str) -> LaserScan:
    ranges = np.asarray(m.get("ranges", []), dtype=np.float32)
    start, end = float(m.get("start_angle", 0.0)), float(m.get("end_angle", 0.0))
    inc = (end - start) / (ranges.shape[0] - 1) if ranges.shape[0] > 1 else 0.0
    intens = m.get("intensities")
    pose = m.get("pose") or {}  # the scan's origin in its frame (Foxglove's schema)
    (x, y, _), q = _xyz(pose.get("position")), _quat(pose.get("orientation"))
    yaw = quaternion_yaw(q) if any(q) else 0.0
    return LaserScan(
        _stamp_fox(m, t),
        frame_name(str(m.get("frame_id", ""))),
        start,
        inc,
        0.0,
        float("inf"),
        ranges,
        None if intens is None or len(intens) == 0 else np.asarray(intens, dtype=np.float32),
        (x, y, yaw),
    )


def _ros_range(m: Any, t: int, topic: str) -> RangeReading:
    return RangeReading(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        float(m.range),
        float(m.min_range),
        float(m.max_range),
        float(m.field_of_view),
        int(m.radiation_type),
    )


def _ros_compressed(m: Any, t: int, topic: str) -> Image:
    fmt = m.format.lower()
    enc = "png" if "png" in fmt else "jpeg"
    return Image(_stamp_ros(m.header, t), frame_name(m.header.frame_id), enc, _bytes(m.data))


def _ros_raw_image(m: Any, t: int, topic: str) -> Image:
    return Image(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        m.encoding,
        _bytes(m.data),
        int(m.width),
        int(m.height),
        int(m.step),
        bool(m.is_bigendian),
    )


def _fox_compressed(m: Mapping[str, Any], t: int, topic: str) -> Image:
    fmt = str(m.get("format", "jpeg")).lower()
    enc = "png" if "png" in fmt else "jpeg"
    return Image(
        _stamp_fox(m, t), frame_name(str(m.get("frame_id", ""))), enc, _bytes(m.get("data", b""))
    )


def _fox_raw_image(m: Mapping[str, Any], t: int, topic: str) -> Image:
    return Image(
        _stamp_fox(m, t),
        frame_name(str(m.get("frame_id", ""))),
        str(m.get("encoding", "")),
        _bytes(m.get("data", b"")),
        int(m.get("width", 0)),
        int(m.get("height", 0)),
        int(m.get("step", 0)),
    )


def _ros_camera_info(m: Any, t: int, topic: str) -> CameraInfo:
    ros1 = not hasattr(m, "k")  # ROS 1 names the matrices D, K, R, P
    return CameraInfo(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        int(m.width),
        int(m.height),
        m.distortion_model,
        np.asarray(m.D if ros1 else m.d, dtype=np.float64),
        np.asarray(m.K if ros1 else m.k, dtype=np.float64).reshape(3, 3),
        np.asarray(m.P if ros1 else m.p, dtype=np.float64).reshape(3, 4),
    )


def _fox_camera_info(m: Mapping[str, Any], t: int, topic: str) -> CameraInfo:
    p = np.asarray(m.get("P", np.zeros(12)), dtype=np.float64)
    return CameraInfo(
        _stamp_fox(m, t),
        frame_name(str(m.get("frame_id", ""))),
        int(m.get("width", 0)),
        int(m.get("height", 0)),
        str(m.get("distortion_model", "")),
        np.asarray(m.get("D", []), dtype=np.float64),
        np.asarray(m.get("K", np.zeros(9)), dtype=np.float64).reshape(3, 3),
        p.reshape(3, 4) if p.size == 12 else None,
    )


def _ros_pose_stamped(m: Any, t: int, topic: str) -> PoseStamped:
    p = m.pose
    return PoseStamped(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        _ros_xyz(p.position),
        _ros_quat(p.orientation),
    )


def _ros_pose_cov(m: Any, t: int, topic: str) -> PoseStamped:
    p = m.pose.pose
    return PoseStamped(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        _ros_xyz(p.position),
        _ros_quat(p.orientation),
    )


def _ros_odom(m: Any, t: int, topic: str) -> PoseStamped:
    p = m.pose.pose
    return PoseStamped(
        _stamp_ros(m.header, t),
        frame_name(m.header.frame_id),
        _ros_xyz(p.position),
        _ros_quat(p.orientation),
        frame_name(m.child_frame_id),
    )


def _fox_pose(m: Mapping[str, Any], t: int, topic: str) -> PoseStamped:
    p = m.get("pose") or {}
    return PoseStamped(
        _stamp_fox(m, t),
        frame_name(str(m.get("frame_id", ""))),
        _xyz(p.get("position")),
        _quat(p.get("orientation")),
    )


def _is_static(topic: str) -> bool:
    return "tf_static" in topic


def _ros_tf(m: Any, t: int, topic: str) -> list[Transform]:
    static = _is_static(topic)
    return [
        Transform(
            _stamp_ros(tr.header, t),
            frame_name(tr.header.frame_id),
            frame_name(tr.child_frame_id),
            _ros_xyz(tr.transform.translation),
            _ros_quat(tr.transform.rotation),
            static,
        )
        for tr in m.transforms
    ]


def _fox_tf_one(m: Mapping[str, Any], t: int, static: bool) -> Transform:
    return Transform(
        _stamp_fox(m, t),
        frame_name(str(m.get("parent_frame_id", ""))),
        frame_name(str(m.get("child_frame_id", ""))),
        _xyz(m.get("translation")),
        _quat(m.get("rotation")),
        static,
    )


def _fox_tf(m: Mapping[str, Any], t: int, topic: str) -> list[Transform]:
    return [_fox_tf_one(m, t, _is_static(topic))]


def _fox_tfs(m: Mapping[str, Any], t: int, topic: str) -> list[Transform]:
    return [_fox_tf_one(x, t, _is_static(topic)) for x in m.get("transforms", [])]


NORMALISERS: dict[str, Callable[[Any, int, str], Any]] = {
    "sensor_msgs/msg/LaserScan": _ros_laser,
    "foxglove.LaserScan": _fox_laser,
    "sensor_msgs/msg/Range": _ros_range,
    "sensor_msgs/msg/CompressedImage": _ros_compressed,
    "sensor_msgs/msg/Image": _ros_raw_image,
    "foxglove.CompressedImage": _fox_compressed,
    "foxglove.RawImage": _fox_raw_image,
    "sensor_msgs/msg/CameraInfo": _ros_camera_info,
    "foxglove.CameraCalibration": _fox_camera_info,
    "geometry_msgs/msg/PoseStamped": _ros_pose_stamped,
    "geometry_msgs/msg/PoseWithCovarianceStamped": _ros_pose_cov,
    "nav_msgs/msg/Odometry": _ros_odom,
    "foxglove.PoseInFrame": _fox_pose,
    "tf2_msgs/msg/TFMessage": _ros_tf,
    "tf/msg/tfMessage": _ros_tf,
    "foxglove.FrameTransform": _fox_tf,
    "foxglove.FrameTransforms": _fox_tfs,
}


def cdr_header(data: bytes | memoryview) -> tuple[int, str] | None:
    """The ``header.stamp`` (ns) and ``frame_id`` of a message that starts with a
    std_msgs/Header, without decoding it.

    CDR: 4-byte encapsulation, int32 sec, uint32 nanosec, uint32 length (with the NUL), chars.
    ROS 1: uint32 seq, uint32 sec, uint32 nsec, uint32 length (no NUL), chars. The two are told
    apart by the NUL that ends every CDR string (a ROS 1 frame id holds none).
    Returns None when the bytes look like neither.
    """
    raw = bytes(data[:4096])
    if len(raw) < 16:
        return None
    if raw[1] in (0, 1):
        order: Literal["little", "big"] = "little" if raw[1] == 1 else "big"
        n = int.from_bytes(raw[12:16], order)
        if n >= 1 and 16 + n <= len(raw) and raw[16 + n - 1] == 0:
            sec = int.from_bytes(raw[4:8], order, signed=True)
            stamp = sec * 1_000_000_000 + int.from_bytes(raw[8:12], order)
            return stamp, frame_name(raw[16 : 16 + n - 1].decode("utf-8", errors="replace"))
    n = int.from_bytes(raw[12:16], "little")
    if 16 + n <= len(raw) and 0 not in raw[16 : 16 + n]:
        stamp = int.from_bytes(raw[4:8], "little") * 1_000_000_000
        stamp += int.from_bytes(raw[8:12], "little")
        return stamp, frame_name(raw[16 : 16 + n].decode("utf-8", errors="replace"))
    return None


def header_first(typename: str) -> bool:
    """Whether a type's CDR form starts with a std_msgs/Header (see :func:`cdr_header`)."""
    return typename in _HEADER_FIRST


def decode_error(path: str, topic: str, log_time: int, err: Exception) -> DecodeError:
    """A :class:`DecodeError` naming the file, the topic and the message's log time."""
    return DecodeError(
        f"cannot decode message on {topic} at log time {log_time} ns: {type(err).__name__}: {err}",
        path,
        "the file's schema does not match its data; --salvage skips such messages",
    )
