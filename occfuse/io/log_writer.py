"""Writing ROS 2 MCAP logs (profile ``ros2``, zstd chunks, ``ros2msg`` schemas).

Schemas come from rosbags' ROS 2 Humble type store, so ROS 2 tools, Foxglove and any MCAP
reader decode the files. Used by the simulator, the importers and the tests. The file is written
to a temporary name and renamed when the writer closes without error.
"""

from __future__ import annotations

import contextlib
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from occfuse import __version__
from occfuse.io.atomic import atomic_path
from occfuse.types import CameraInfo, Image, LaserScan, PoseStamped, RangeReading, Transform

# QoS that ROS 2 expects for /tf_static (transient local), as rosbag2 records it.
_LATCHED_QOS = (
    "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 1\n"
    "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n"
    "  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
    "  avoid_ros_namespace_conventions: false\n"
)


def _store() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


class LogWriter:
    """Write a ROS 2 MCAP log.

    Use as a context manager; on an exception inside the block no file is left behind.

    Parameters
    ----------
    path
        The ``.mcap`` file to write.
    overwrite
        Replace an existing file.
    chunk_size
        Uncompressed bytes per chunk (smaller chunks: finer salvage, more index).
    """

    def __init__(
        self, path: str | os.PathLike[str], overwrite: bool = False, chunk_size: int = 1 << 20
    ) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        self.chunk_size = chunk_size
        self.store = _store()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}

    def __enter__(self) -> LogWriter:
        self._ctx = atomic_path(self.path, self.overwrite)
        tmp = self._ctx.__enter__()
        self._stream = tmp.open("wb")
        self._writer = Writer(
            self._stream, chunk_size=self.chunk_size, compression=CompressionType.ZSTD
        )
        self._writer.start(profile="ros2", library=f"occfuse {__version__}")
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is None:
            try:  # finishing writes the summary: a full disk here must not commit the file
                self._writer.finish()
                self._stream.close()
            except BaseException as err:
                with contextlib.suppress(OSError):  # (flushing the rest fails the same way)
                    self._stream.close()
                # the temporary is removed, and an OS error becomes one naming the log
                self._ctx.__exit__(type(err), err, err.__traceback__)
                raise
        else:
            with contextlib.suppress(OSError):
                self._stream.close()
        self._ctx.__exit__(exc_type, exc, tb)

    # -- generic -----------------------------------------------------------------------------

    def channel(self, topic: str, msgtype: str) -> int:
        """The channel id for ``topic`` with ROS 2 type ``msgtype``, registered on first use."""
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = self._schemas.get(msgtype)
        if sid is None:
            text, _ = self.store.generate_msgdef(msgtype, ros_version=2)
            sid = self._writer.register_schema(msgtype, "ros2msg", text.encode())
            self._schemas[msgtype] = sid
        meta = {"offered_qos_profiles": _LATCHED_QOS} if "tf_static" in topic else {}
        cid = self._writer.register_channel(topic, "cdr", sid, meta)
        self._channels[topic] = cid
        return cid

    def write(self, topic: str, msgtype: str, msg: Any, log_time_ns: int) -> None:
        """Serialise a rosbags message object of ``msgtype`` and write it at ``log_time_ns``."""
        cid = self.channel(topic, msgtype)
        data = self.store.serialize_cdr(msg, msgtype)
        seq = self._seq.get(cid, 0)
        self._seq[cid] = seq + 1
        self._writer.add_message(cid, log_time_ns, bytes(data), log_time_ns, sequence=seq)

    def msg(self, msgtype: str, **fields: Any) -> Any:
        """Construct a rosbags message object of ``msgtype``."""
        return self.store.types[msgtype](**fields)

    def header(self, stamp_ns: int, frame_id: str) -> Any:
        """A ``std_msgs/msg/Header``."""
        t = self.msg(
            "builtin_interfaces/msg/Time",
            sec=int(stamp_ns // 1_000_000_000),
            nanosec=int(stamp_ns % 1_000_000_000),
        )
        return self.msg("std_msgs/msg/Header", stamp=t, frame_id=frame_id)

    # -- value types -------------------------------------------------------------------------

    def write_scan(self, topic: str, scan: LaserScan, log_time_ns: int | None = None) -> None:
        """Write a :class:`LaserScan` as ``sensor_msgs/msg/LaserScan``."""
        n = scan.ranges.shape[0]
        inten = scan.intensities if scan.intensities is not None else np.zeros(0, np.float32)
        m = self.msg(
            "sensor_msgs/msg/LaserScan",
            header=self.header(scan.stamp_ns, scan.frame_id),
            angle_min=scan.angle_min,
            angle_max=scan.angle_min + scan.angle_increment * (n - 1),
            angle_increment=scan.angle_increment,
            time_increment=0.0,
            scan_time=0.0,
            range_min=scan.range_min,
            range_max=scan.range_max,
            ranges=np.asarray(scan.ranges, np.float32),
            intensities=np.asarray(inten, np.float32),
        )
        self.write(topic, "sensor_msgs/msg/LaserScan", m, _t(log_time_ns, scan.stamp_ns))

    def write_range(self, topic: str, r: RangeReading, log_time_ns: int | None = None) -> None:
        """Write a :class:`RangeReading` as ``sensor_msgs/msg/Range``."""
        m = self.msg(
            "sensor_msgs/msg/Range",
            header=self.header(r.stamp_ns, r.frame_id),
            radiation_type=r.radiation_type,
            field_of_view=r.field_of_view,
            min_range=r.min_range,
            max_range=r.max_range,
            range=r.range_m,
        )
        self.write(topic, "sensor_msgs/msg/Range", m, _t(log_time_ns, r.stamp_ns))

    def write_image(self, topic: str, img: Image, log_time_ns: int | None = None) -> None:
        """Write an :class:`Image`: compressed (jpeg/png) or raw, by its encoding."""
        data = np.frombuffer(img.data, dtype=np.uint8)
        hdr = self.header(img.stamp_ns, img.frame_id)
        if img.encoding in ("jpeg", "png"):
            m = self.msg(
                "sensor_msgs/msg/CompressedImage", header=hdr, format=img.encoding, data=data
            )
            self.write(topic, "sensor_msgs/msg/CompressedImage", m, _t(log_time_ns, img.stamp_ns))
            return
        # ROS readers need the row length; an Image made without one has unpadded rows
        step = img.step or (len(img.data) // img.height if img.height > 0 else 0)
        m = self.msg(
            "sensor_msgs/msg/Image",
            header=hdr,
            height=img.height,
            width=img.width,
            encoding=img.encoding,
            is_bigendian=0,
            step=step,
            data=data,
        )
        self.write(topic, "sensor_msgs/msg/Image", m, _t(log_time_ns, img.stamp_ns))

    def write_camera_info(self, topic: str, ci: CameraInfo, log_time_ns: int | None = None) -> None:
        """Write a :class:`CameraInfo` as ``sensor_msgs/msg/CameraInfo``."""
        p = ci.p if ci.p is not None else np.hstack([ci.k, np.zeros((3, 1))])
        roi = self.msg(
            "sensor_msgs/msg/RegionOfInterest",
            x_offset=0,
            y_offset=0,
            height=0,
            width=0,
            do_rectify=False,
        )
        m = self.msg(
            "sensor_msgs/msg/CameraInfo",
            header=self.header(ci.stamp_ns, ci.frame_id),
            height=ci.height,
            width=ci.width,
            distortion_model=ci.distortion_model,
            d=np.asarray(ci.d, np.float64),
            k=np.asarray(ci.k, np.float64).ravel(),
            r=np.eye(3).ravel(),
            p=np.asarray(p, np.float64).ravel(),
            binning_x=0,
            binning_y=0,
            roi=roi,
        )
        self.write(topic, "sensor_msgs/msg/CameraInfo", m, _t(log_time_ns, ci.stamp_ns))

    def _pose(self, pose: PoseStamped) -> Any:
        point = self.msg(
            "geometry_msgs/msg/Point", x=pose.position[0], y=pose.position[1], z=pose.position[2]
        )
        q = self.msg(
            "geometry_msgs/msg/Quaternion",
            x=pose.orientation[0],
            y=pose.orientation[1],
            z=pose.orientation[2],
            w=pose.orientation[3],
        )
        return self.msg("geometry_msgs/msg/Pose", position=point, orientation=q)

    def write_pose(self, topic: str, pose: PoseStamped, log_time_ns: int | None = None) -> None:
        """Write a :class:`PoseStamped` as ``geometry_msgs/msg/PoseStamped``."""
        m = self.msg(
            "geometry_msgs/msg/PoseStamped",
            header=self.header(pose.stamp_ns, pose.frame_id),
            pose=self._pose(pose),
        )
        self.write(topic, "geometry_msgs/msg/PoseStamped", m, _t(log_time_ns, pose.stamp_ns))

    def write_odometry(self, topic: str, pose: PoseStamped, log_time_ns: int | None = None) -> None:
        """Write a :class:`PoseStamped` as ``nav_msgs/msg/Odometry`` (zero twist, covariance)."""
        pwc = self.msg(
            "geometry_msgs/msg/PoseWithCovariance", pose=self._pose(pose), covariance=np.zeros(36)
        )
        zero = self.msg("geometry_msgs/msg/Vector3", x=0.0, y=0.0, z=0.0)
        twist = self.msg(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=self.msg("geometry_msgs/msg/Twist", linear=zero, angular=zero),
            covariance=np.zeros(36),
        )
        m = self.msg(
            "nav_msgs/msg/Odometry",
            header=self.header(pose.stamp_ns, pose.frame_id),
            child_frame_id=pose.child_frame_id or "base_link",
            pose=pwc,
            twist=twist,
        )
        self.write(topic, "nav_msgs/msg/Odometry", m, _t(log_time_ns, pose.stamp_ns))

    def write_transforms(
        self, topic: str, transforms: list[Transform], log_time_ns: int | None = None
    ) -> None:
        """Write transforms as one ``tf2_msgs/msg/TFMessage`` (``/tf_static`` or ``/tf``)."""
        items = []
        for tr in transforms:
            v = self.msg(
                "geometry_msgs/msg/Vector3",
                x=tr.translation[0],
                y=tr.translation[1],
                z=tr.translation[2],
            )
            q = self.msg(
                "geometry_msgs/msg/Quaternion",
                x=tr.rotation[0],
                y=tr.rotation[1],
                z=tr.rotation[2],
                w=tr.rotation[3],
            )
            items.append(
                self.msg(
                    "geometry_msgs/msg/TransformStamped",
                    header=self.header(tr.stamp_ns, tr.parent),
                    child_frame_id=tr.child,
                    transform=self.msg("geometry_msgs/msg/Transform", translation=v, rotation=q),
                )
            )
        stamp = transforms[0].stamp_ns if transforms else 0
        m = self.msg("tf2_msgs/msg/TFMessage", transforms=items)
        self.write(topic, "tf2_msgs/msg/TFMessage", m, _t(log_time_ns, stamp))

    def write_occupancy_grid(
        self,
        topic: str,
        values: np.ndarray,
        origin: tuple[float, float],
        resolution: float,
        stamp_ns: int,
        frame_id: str = "map",
    ) -> None:
        """Write an int8 (rows, cols) array in OccupancyGrid values (0..100, -1 unknown)."""
        rows, cols = values.shape
        meta = self.msg(
            "nav_msgs/msg/MapMetaData",
            map_load_time=self.header(stamp_ns, frame_id).stamp,
            resolution=float(resolution),
            width=cols,
            height=rows,
            origin=self._pose(
                PoseStamped(
                    stamp_ns, frame_id, (float(origin[0]), float(origin[1]), 0.0), (0, 0, 0, 1.0)
                )
            ),
        )
        m = self.msg(
            "nav_msgs/msg/OccupancyGrid",
            header=self.header(stamp_ns, frame_id),
            info=meta,
            data=np.ascontiguousarray(values, dtype=np.int8).ravel(),
        )
        self.write(topic, "nav_msgs/msg/OccupancyGrid", m, stamp_ns)

    def write_path(self, topic: str, xy: np.ndarray, stamp_ns: int, frame_id: str = "map") -> None:
        """Write (n, 2) waypoints in metres as ``nav_msgs/msg/Path``.

        Each pose faces the next waypoint (the last one keeps the last segment's heading; a
        single waypoint faces +x); all carry the path's stamp and frame.
        """
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        step = np.diff(xy, axis=0)
        yaw = np.arctan2(step[:, 1], step[:, 0]) if len(step) else np.zeros(0)
        yaw = np.r_[yaw, yaw[-1:]] if len(yaw) else np.zeros(len(xy))
        poses = [
            self.msg(
                "geometry_msgs/msg/PoseStamped",
                header=self.header(stamp_ns, frame_id),
                pose=self._pose(
                    PoseStamped(
                        stamp_ns, frame_id, (float(x), float(y), 0.0), yaw_quaternion(float(a))
                    )
                ),
            )
            for (x, y), a in zip(xy, yaw, strict=True)
        ]
        m = self.msg("nav_msgs/msg/Path", header=self.header(stamp_ns, frame_id), poses=poses)
        self.write(topic, "nav_msgs/msg/Path", m, stamp_ns)


def _t(log_time_ns: int | None, stamp_ns: int) -> int:
    return stamp_ns if log_time_ns is None else log_time_ns


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by ``yaw`` about +z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
