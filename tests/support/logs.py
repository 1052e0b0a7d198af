"""Tiny robot logs with known values, written by several independent writers.

One set of known values (:func:`sample_items`) is written as ROS 2 MCAP by occfuse's own
:class:`~occfuse.io.log_writer.LogWriter`, by rosbags' rosbag2 writer (a bag folder) and by
mcap-ros2-support; and, as far as Foxglove has the types, as Foxglove JSON and protobuf MCAP.
Reading any of them back must give exactly these values.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Callable, Iterable
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any, NamedTuple

import cv2
import numpy as np
import pytest

from occfuse.types import CameraInfo, Image, LaserScan, PoseStamped, RangeReading, Transform

# ---------------------------------------------------------------------------------------------
# Known values.

T0 = 1_700_000_000_000_000_000  # ns; a realistic epoch time, well above 2**32 s·1e9
MS = 1_000_000

SCAN_T = "sensor_msgs/msg/LaserScan"
RANGE_T = "sensor_msgs/msg/Range"
CIMG_T = "sensor_msgs/msg/CompressedImage"
IMG_T = "sensor_msgs/msg/Image"
CINFO_T = "sensor_msgs/msg/CameraInfo"
POSE_T = "geometry_msgs/msg/PoseStamped"
POSECOV_T = "geometry_msgs/msg/PoseWithCovarianceStamped"
ODOM_T = "nav_msgs/msg/Odometry"
TF_T = "tf2_msgs/msg/TFMessage"


class Item(NamedTuple):
    """One message to write: topic, ROS 2 type, the value it must read back as, log time."""

    topic: str
    msgtype: str
    value: Any
    log_time: int


def textured_image(height: int = 48, width: int = 64) -> np.ndarray:
    """A smooth synthetic BGR uint8 image (gradients plus a checker) that JPEG keeps well."""
    y, x = np.mgrid[0:height, 0:width]
    b = (x * 255 // max(width - 1, 1)).astype(np.uint8)
    g = (y * 255 // max(height - 1, 1)).astype(np.uint8)
    r = np.where(((x // 16) + (y // 16)) % 2 == 0, 200, 60).astype(np.uint8)
    return np.dstack([b, g, r])


def jpeg_bytes(bgr: np.ndarray, quality: int = 95) -> bytes:
    """``bgr`` encoded as JPEG with OpenCV."""
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return buf.tobytes()


def yaw_q(yaw: float) -> tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a yaw about +z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def scan_value(i: int, stamp_ns: int, n: int = 11) -> LaserScan:
    """A scan with known float32 ranges (one ``inf``, one ``nan``) and intensities."""
    ranges = (np.arange(n, dtype=np.float32) * 0.25 + 1.0 + i).astype(np.float32)
    ranges[2] = np.inf
    ranges[3] = np.nan
    intens = np.linspace(0, 100, n, dtype=np.float32)
    # float32-exact angles so that every writer and reader agrees bit for bit
    return LaserScan(stamp_ns, "laser", -1.5, 0.25, 0.0625, 30.0, ranges, intens)


def sample_items() -> list[Item]:
    """The messages of the sample log: every ROS 2 type occfuse reads, with known values."""
    bgr = textured_image()
    rgb = np.ascontiguousarray(bgr[:, :, ::-1])
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    k = np.array([[50.0, 0, 32.0], [0, 50.0, 24.0], [0, 0, 1]])
    p = np.hstack([k, np.zeros((3, 1))])
    tf = [
        Transform(T0, "base_link", "laser", (0.2, 0.0, 0.3), yaw_q(0.0), True),
        Transform(T0, "base_link", "camera", (0.1, -0.05, 0.5), yaw_q(math.pi / 2), True),
    ]
    items = [Item("/tf_static", TF_T, tf, T0)]
    for i in range(3):
        t = T0 + (i + 1) * 100 * MS
        items += [
            Item("/scan", SCAN_T, scan_value(i, t - 5 * MS), t),
            Item(
                "/sonar",
                RANGE_T,
                RangeReading(t + 1, f"sonar_{i}", 1.5 + i, 0.125, 5.0, 0.4375, 0),
                t + 1,
            ),
            Item(
                "/pose",
                POSE_T,
                PoseStamped(t + 2, "map", (1.0 + i, -2.0, 0.0), yaw_q(0.1 * i)),
                t + 2,
            ),
            Item(
                "/odom",
                ODOM_T,
                PoseStamped(t + 3, "odom", (0.5 * i, 0.25, 0.0), yaw_q(-0.2 * i), "base_link"),
                t + 3,
            ),
        ]
    t = T0 + 500 * MS
    items += [
        Item("/amcl_pose", POSECOV_T, PoseStamped(t, "map", (3.0, 4.0, 0.0), yaw_q(1.0)), t),
        Item(
            "/camera/camera_info",
            CINFO_T,
            CameraInfo(
                t, "camera", 64, 48, "plumb_bob", np.array([0.1, -0.02, 0.0, 0.0, 0.001]), k, p
            ),
            t,
        ),
        Item(
            "/camera/image/compressed",
            CIMG_T,
            Image(t + 1, "camera", "jpeg", jpeg_bytes(bgr)),
            t + 1,
        ),
        Item(
            "/camera/image_raw",
            IMG_T,
            Image(t + 2, "camera", "rgb8", rgb.tobytes(), 64, 48, 192),
            t + 2,
        ),
        Item(
            "/camera/image_mono",
            IMG_T,
            Image(t + 3, "camera", "mono8", gray.tobytes(), 64, 48, 64),
            t + 3,
        ),
    ]
    return items


# ---------------------------------------------------------------------------------------------
# Building ROS 2 messages from the values, with a factory ``mk(msgtype, **fields)`` so that
# the same code makes rosbags message objects and mcap-ros2-support dicts.

Mk = Callable[..., Any]


def _time(mk: Mk, ns: int) -> Any:
    return mk("builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(mk: Mk, ns: int, frame: str) -> Any:
    return mk("std_msgs/msg/Header", stamp=_time(mk, ns), frame_id=frame)


def _pose(mk: Mk, p: PoseStamped) -> Any:
    x, y, z = p.position
    qx, qy, qz, qw = p.orientation
    return mk(
        "geometry_msgs/msg/Pose",
        position=mk("geometry_msgs/msg/Point", x=x, y=y, z=z),
        orientation=mk("geometry_msgs/msg/Quaternion", x=qx, y=qy, z=qz, w=qw),
    )


def _twist_cov(mk: Mk) -> Any:
    zero = mk("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=0.0)
    return mk(
        "geometry_msgs/msg/TwistWithCovariance",
        twist=mk("geometry_msgs/msg/Twist", linear=zero, angular=zero),
        covariance=np.zeros(36),
    )


def ros_message(mk: Mk, item: Item) -> Any:
    """The ROS 2 message of ``item`` built with ``mk``."""
    v, t = item.value, item.msgtype
    if t == SCAN_T:
        n = v.ranges.shape[0]
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            angle_min=v.angle_min,
            angle_max=v.angle_min + v.angle_increment * (n - 1),
            angle_increment=v.angle_increment,
            time_increment=0.0,
            scan_time=0.1,
            range_min=v.range_min,
            range_max=v.range_max,
            ranges=v.ranges,
            intensities=v.intensities,
        )
    if t == RANGE_T:
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            radiation_type=v.radiation_type,
            field_of_view=v.field_of_view,
            min_range=v.min_range,
            max_range=v.max_range,
            range=v.range_m,
        )
    if t == CIMG_T:
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            format=v.encoding,
            data=np.frombuffer(v.data, np.uint8),
        )
    if t == IMG_T:
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            height=v.height,
            width=v.width,
            encoding=v.encoding,
            is_bigendian=0,
            step=v.step,
            data=np.frombuffer(v.data, np.uint8),
        )
    if t == CINFO_T:
        roi = mk(
            "sensor_msgs/msg/RegionOfInterest",
            x_offset=0,
            y_offset=0,
            height=0,
            width=0,
            do_rectify=False,
        )
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            height=v.height,
            width=v.width,
            distortion_model=v.distortion_model,
            d=v.d,
            k=v.k.ravel(),
            r=np.eye(3).ravel(),
            p=v.p.ravel(),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
    if t == POSE_T:
        return mk(t, header=_header(mk, v.stamp_ns, v.frame_id), pose=_pose(mk, v))
    if t == POSECOV_T:
        pwc = mk(
            "geometry_msgs/msg/PoseWithCovariance",
            pose=_pose(mk, v),
            covariance=np.arange(36, dtype=np.float64),
        )
        return mk(t, header=_header(mk, v.stamp_ns, v.frame_id), pose=pwc)
    if t == ODOM_T:
        pwc = mk("geometry_msgs/msg/PoseWithCovariance", pose=_pose(mk, v), covariance=np.zeros(36))
        return mk(
            t,
            header=_header(mk, v.stamp_ns, v.frame_id),
            child_frame_id=v.child_frame_id,
            pose=pwc,
            twist=_twist_cov(mk),
        )
    if t == TF_T:
        out = []
        for tr in v:
            vec = mk(
                "geometry_msgs/msg/Vector3",
                x=tr.translation[0],
                y=tr.translation[1],
                z=tr.translation[2],
            )
            q = mk(
                "geometry_msgs/msg/Quaternion",
                x=tr.rotation[0],
                y=tr.rotation[1],
                z=tr.rotation[2],
                w=tr.rotation[3],
            )
            out.append(
                mk(
                    "geometry_msgs/msg/TransformStamped",
                    header=_header(mk, tr.stamp_ns, tr.parent),
                    child_frame_id=tr.child,
                    transform=mk("geometry_msgs/msg/Transform", translation=vec, rotation=q),
                )
            )
        return mk(t, transforms=out)
    raise AssertionError(f"no builder for {t}")


def humble_store() -> Any:
    """rosbags' ROS 2 Humble type store."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


def rosbags_mk(store: Any) -> Mk:
    """A message factory for :func:`ros_message` that makes rosbags objects of ``store``."""

    def mk(msgtype: str, **kw: Any) -> Any:
        return store.types[msgtype](**kw)

    return mk


def _dict_mk(msgtype: str, **kw: Any) -> dict[str, Any]:
    """mcap-ros2-support takes dicts; uint8 arrays as bytes, other arrays as lists."""
    out: dict[str, Any] = {}
    for k, v in kw.items():
        if isinstance(v, np.ndarray):
            v = v.tobytes() if v.dtype == np.uint8 else v.tolist()
        out[k] = v
    return out


# ---------------------------------------------------------------------------------------------
# Writers.


def write_with_occfuse(path: Path, items: Iterable[Item], chunk_size: int = 1 << 20) -> Path:
    """Write ``items`` with occfuse's LogWriter (its value-type methods where it has one)."""
    from occfuse.io.log_writer import LogWriter

    with LogWriter(path, chunk_size=chunk_size) as w:
        methods = {
            SCAN_T: w.write_scan,
            RANGE_T: w.write_range,
            CIMG_T: w.write_image,
            IMG_T: w.write_image,
            CINFO_T: w.write_camera_info,
            POSE_T: w.write_pose,
            ODOM_T: w.write_odometry,
            TF_T: w.write_transforms,
        }
        for it in items:
            if it.msgtype in methods:
                methods[it.msgtype](it.topic, it.value, it.log_time)
            else:  # no value-type method (PoseWithCovarianceStamped): the generic one
                w.write(it.topic, it.msgtype, ros_message(w.msg, it), it.log_time)
    return path


def write_with_rosbags(folder: Path, items: Iterable[Item]) -> Path:
    """Write ``items`` as a rosbag2 bag folder with MCAP storage, using rosbags."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = humble_store()
    mk = rosbags_mk(store)
    conns: dict[str, Any] = {}
    with Writer(folder, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        for it in items:
            if it.topic not in conns:
                conns[it.topic] = w.add_connection(it.topic, it.msgtype, typestore=store)
            data = store.serialize_cdr(ros_message(mk, it), it.msgtype)
            w.write(conns[it.topic], it.log_time, data)
    return folder


def write_with_mcap_ros2(path: Path, items: Iterable[Item]) -> Path:
    """Write ``items`` with mcap-ros2-support's writer (its own CDR encoder)."""
    from mcap_ros2.writer import Writer

    store = humble_store()
    schemas: dict[str, Any] = {}
    with path.open("wb") as f, Writer(f) as w:
        for it in items:
            if it.msgtype not in schemas:
                text, _ = store.generate_msgdef(it.msgtype, ros_version=2)
                schemas[it.msgtype] = w.register_msgdef(it.msgtype, text)
            w.write_message(
                it.topic,
                schemas[it.msgtype],
                ros_message(_dict_mk, it),
                log_time=it.log_time,
                publish_time=it.log_time,
            )
    return path


# -- Foxglove ---------------------------------------------------------------------------------

FOX_TYPES = {
    SCAN_T: "foxglove.LaserScan",
    POSE_T: "foxglove.PoseInFrame",
    TF_T: "foxglove.FrameTransforms",
    CIMG_T: "foxglove.CompressedImage",
    IMG_T: "foxglove.RawImage",
    CINFO_T: "foxglove.CameraCalibration",
}


def foxglove_items() -> list[Item]:
    """The sample items whose types Foxglove schemas have (not sonar, odometry, covariance)."""
    return [it for it in sample_items() if it.msgtype in FOX_TYPES]


def _fox_time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _fox_xyz(v: tuple[float, ...]) -> dict[str, float]:
    return dict(zip("xyz", v, strict=True))


def _fox_quat(q: tuple[float, ...]) -> dict[str, float]:
    return dict(zip("xyzw", q, strict=True))


def foxglove_dict(item: Item) -> dict[str, Any]:
    """The Foxglove message of ``item`` as a JSON-shaped dict (bytes left as bytes)."""
    v, t = item.value, item.msgtype
    if t == SCAN_T:
        n = v.ranges.shape[0]
        return {
            "timestamp": _fox_time(v.stamp_ns),
            "frame_id": v.frame_id,
            "pose": {  # the scan's origin in its frame
                "position": _fox_xyz((v.origin[0], v.origin[1], 0.0)),
                "orientation": _fox_quat(
                    (0.0, 0.0, math.sin(v.origin[2] / 2), math.cos(v.origin[2] / 2))
                ),
            },
            "start_angle": v.angle_min,
            "end_angle": v.angle_min + v.angle_increment * (n - 1),
            "ranges": [float(r) for r in v.ranges],
            "intensities": [float(x) for x in v.intensities],
        }
    if t == POSE_T:
        return {
            "timestamp": _fox_time(v.stamp_ns),
            "frame_id": v.frame_id,
            "pose": {"position": _fox_xyz(v.position), "orientation": _fox_quat(v.orientation)},
        }
    if t == TF_T:
        return {
            "transforms": [
                {
                    "timestamp": _fox_time(tr.stamp_ns),
                    "parent_frame_id": tr.parent,
                    "child_frame_id": tr.child,
                    "translation": _fox_xyz(tr.translation),
                    "rotation": _fox_quat(tr.rotation),
                }
                for tr in v
            ]
        }
    if t == CIMG_T:
        return {
            "timestamp": _fox_time(v.stamp_ns),
            "frame_id": v.frame_id,
            "data": v.data,
            "format": v.encoding,
        }
    if t == IMG_T:
        return {
            "timestamp": _fox_time(v.stamp_ns),
            "frame_id": v.frame_id,
            "width": v.width,
            "height": v.height,
            "encoding": v.encoding,
            "step": v.step,
            "data": v.data,
        }
    if t == CINFO_T:
        return {
            "timestamp": _fox_time(v.stamp_ns),
            "frame_id": v.frame_id,
            "width": v.width,
            "height": v.height,
            "distortion_model": v.distortion_model,
            "D": v.d.tolist(),
            "K": v.k.ravel().tolist(),
            "R": np.eye(3).ravel().tolist(),
            "P": v.p.ravel().tolist(),
        }
    raise AssertionError(f"no Foxglove form for {t}")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, bytes):
        return base64.b64encode(obj).decode("ascii")  # Foxglove JSON: bytes as base64
    raise TypeError(type(obj))


def _json_float(x: float) -> Any:
    return x if math.isfinite(x) else None


def write_foxglove_json(path: Path, items: Iterable[Item]) -> Path:
    """Write ``items`` as Foxglove JSON (schema encoding ``jsonschema``) with the mcap writer.

    JSON has no ``inf``/``nan``: such ranges are written as ``null`` (and read back as nan).
    """
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="occfuse-tests")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for it in items:
            name = FOX_TYPES[it.msgtype]
            if name not in schemas:
                schema = {"title": name, "type": "object"}
                schemas[name] = w.register_schema(name, "jsonschema", json.dumps(schema).encode())
            if it.topic not in channels:
                channels[it.topic] = w.register_channel(it.topic, "json", schemas[name])
            msg = foxglove_dict(it)
            if "ranges" in msg:
                msg["ranges"] = [_json_float(r) for r in msg["ranges"]]
            data = json.dumps(msg, default=_json_default).encode()
            w.add_message(channels[it.topic], it.log_time, data, it.log_time)
        w.finish()
    return path


def file_descriptor_set(message_class: Any) -> Any:
    """The FileDescriptorSet of a protobuf class and its dependencies (as mcap-protobuf-support)."""
    from google.protobuf.descriptor_pb2 import FileDescriptorSet

    fds = FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: Any) -> None:
        for dep in fd.dependencies:
            if dep.name not in seen:
                seen.add(dep.name)
                add(dep)
        fd.CopyToProto(fds.file.add())

    add(message_class.DESCRIPTOR.file)
    return fds


def _pb_message(item: Item) -> Any:
    from foxglove_schemas_protobuf import (
        CameraCalibration_pb2,
        CompressedImage_pb2,
        FrameTransforms_pb2,
        LaserScan_pb2,
        PoseInFrame_pb2,
        RawImage_pb2,
    )
    from google.protobuf import json_format

    classes = {
        SCAN_T: LaserScan_pb2.LaserScan,
        POSE_T: PoseInFrame_pb2.PoseInFrame,
        TF_T: FrameTransforms_pb2.FrameTransforms,
        CIMG_T: CompressedImage_pb2.CompressedImage,
        IMG_T: RawImage_pb2.RawImage,
        CINFO_T: CameraCalibration_pb2.CameraCalibration,
    }
    cls = classes[item.msgtype]
    d = foxglove_dict(item)
    raw = {k: d.pop(k) for k in ("data", "ranges") if k in d}
    msg = cls()
    json_format.ParseDict(_pb_times(d), msg)
    if "data" in raw:
        msg.data = raw["data"]
    if "ranges" in raw:
        msg.ranges.extend(raw["ranges"])  # protobuf doubles keep inf and nan
    return msg


def _pb_times(d: Any) -> Any:
    """Foxglove JSON time dicts to protobuf JSON's RFC 3339 timestamp strings."""
    if isinstance(d, list):
        return [_pb_times(x) for x in d]
    if not isinstance(d, dict):
        return d
    if set(d) == {"sec", "nsec"}:
        from google.protobuf.timestamp_pb2 import Timestamp

        ts = Timestamp(seconds=d["sec"], nanos=d["nsec"])
        return ts.ToJsonString()
    return {k: _pb_times(v) for k, v in d.items()}


def write_foxglove_protobuf(path: Path, items: Iterable[Item]) -> Path:
    """Write ``items`` as Foxglove protobuf (schema encoding ``protobuf``) with the mcap writer."""
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="occfuse-tests")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for it in items:
            msg = _pb_message(it)
            name = msg.DESCRIPTOR.full_name
            if name not in schemas:
                data = file_descriptor_set(type(msg)).SerializeToString()
                schemas[name] = w.register_schema(name, "protobuf", data)
            if it.topic not in channels:
                channels[it.topic] = w.register_channel(it.topic, "protobuf", schemas[name])
            w.add_message(channels[it.topic], it.log_time, msg.SerializeToString(), it.log_time)
        w.finish()
    return path


# ---------------------------------------------------------------------------------------------
# Comparing values.


def assert_same_value(got: Any, want: Any, path: str = "value", approx: bool = False) -> None:
    """Assert two normalised values are equal field by field (arrays exactly, nan == nan).

    ``approx`` compares floats and float arrays to 1e-6 relative (for values that went
    through a float32 or a difference, such as a Foxglove scan's angle increment).
    """
    if isinstance(want, list):
        assert isinstance(got, list), f"{path}: {type(got).__name__}, want a list"
        assert len(got) == len(want), f"{path}: {len(got)} items, want {len(want)}"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_same_value(g, w, f"{path}[{i}]", approx)
        return
    if is_dataclass(want):
        assert type(got) is type(want), f"{path}: {type(got).__name__}, want {type(want)}"
        for f in fields(want):
            assert_same_value(
                getattr(got, f.name), getattr(want, f.name), f"{path}.{f.name}", approx
            )
        return
    if isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray), f"{path}: {type(got).__name__}, want an array"
        assert got.shape == want.shape, f"{path}: shape {got.shape}, want {want.shape}"
        if approx:
            np.testing.assert_allclose(got, want, rtol=1e-6, err_msg=path)
        else:
            np.testing.assert_array_equal(got, want, err_msg=path)
        return
    if isinstance(want, float):
        assert isinstance(got, float), f"{path}: {type(got).__name__}, want float"
        if math.isnan(want):
            assert math.isnan(got), f"{path}: {got}, want nan"
        elif approx:
            assert got == pytest.approx(want, rel=1e-6, abs=1e-9), f"{path}: {got} != {want}"
        else:
            assert got == want, f"{path}: {got} != {want}"
        return
    if isinstance(want, tuple):
        assert isinstance(got, tuple) and len(got) == len(want), f"{path}: {got!r} != {want!r}"
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_same_value(float(g) if isinstance(w, float) else g, w, f"{path}[{i}]", approx)
        return
    assert type(got) is type(want) and got == want, f"{path}: {got!r} != {want!r}"


def scan_items(n: int, beams: int = 32, t0: int = T0, dt: int = 100 * MS) -> list[Item]:
    """``n`` scans on ``/scan`` interleaved with a pose on ``/pose`` after each."""
    out = []
    for i in range(n):
        t = t0 + i * dt
        out.append(Item("/scan", SCAN_T, scan_value(i, t, beams), t))
        out.append(
            Item(
                "/pose",
                POSE_T,
                PoseStamped(t + 1, "map", (0.1 * i, 0.0, 0.0), yaw_q(0.01 * i)),
                t + 1,
            )
        )
    return out
