"""Benchmark: reading and decoding a log of laser scans and JPEG images.

Writes (to a temporary folder) a log of 2,000 LaserScans of 360 beams and 300 JPEG images of
640x480 made with OpenCV from a synthetic textured image, then prints messages per second for

* reading and decoding the scans (``LogReader.read("/scan")`` to LaserScan values),
* reading the images (to Image values, still compressed),
* decoding the images to BGR (``Image.bgr``),

and the same scans converted to a ROS 1 bag (``rosbags.rosbag1.Writer``) and to a rosbag2
folder in sqlite3 storage, read and decoded to LaserScan values the same way.

Then TF lookups: the chain ``map -> odom -> base_footprint -> base_link -> laser`` (``map ->
odom`` at 1 Hz, ``odom -> base_footprint`` at 50 Hz, the rest static) looked up at 1,000,000
stamps in one vectorised call (``TfTree.lookup``), and one stamp per call (``lookup_one``, what
build-grid does for each laser scan).

Measures and prints; never fails on time. Targets: scans >= 10,000 msg/s in every container,
TF lookups >= 1,000,000 poses/s.

Run: ``PYTHONPATH=. python bench/read_log.py [--scans N] [--images N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from occfuse.io.log_writer import LogWriter
from occfuse.io.logs import LogReader, RawMessage
from occfuse.types import Image, LaserScan

T0 = 1_700_000_000_000_000_000


S = 1_000_000_000  # ns per second


def textured_image(height: int = 480, width: int = 640, seed: int = 0) -> np.ndarray:
    """A BGR uint8 image with gradients, a checker and mild noise (a realistic JPEG size)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    b = 127 + 100 * np.sin(x / 23.0) * np.cos(y / 31.0)
    g = 255 * y / (height - 1)
    r = np.where(((x // 40) + (y // 40)) % 2 == 0, 190, 70).astype(np.float32)
    img = np.dstack([b, g, r]) + rng.normal(0, 6, (height, width, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def write_log(path: Path, n_scans: int, n_images: int) -> None:
    """2,000 scans at 10 Hz and 300 images at ~1.5 Hz over the same 200 s."""
    beams = 360
    base = textured_image()
    jpegs = []
    for k in range(8):  # a few different frames, so that the images are not all identical
        frame = np.roll(base, 13 * k, axis=1)
        ok, buf = cv2.imencode(".jpg", frame, [cv2.IMWRITE_JPEG_QUALITY, 90])
        assert ok
        jpegs.append(buf.tobytes())
    angles = np.linspace(-math.pi, math.pi, beams, endpoint=False)
    with LogWriter(path) as w:
        scan_dt, img_dt = 100_000_000, (n_scans * 100_000_000) // max(n_images, 1)
        events = [(T0 + i * scan_dt, 0, i) for i in range(n_scans)]
        events += [(T0 + j * img_dt + 1, 1, j) for j in range(n_images)]
        for t, kind, i in sorted(events):
            if kind == 0:
                ranges = (4.0 + 2.0 * np.sin(angles * 3 + i * 0.01)).astype(np.float32)
                scan = LaserScan(
                    t, "laser", float(angles[0]), float(angles[1] - angles[0]), 0.05, 30.0, ranges
                )
                w.write_scan("/scan", scan)
            else:
                w.write_image(
                    "/camera/image/compressed", Image(t, "camera", "jpeg", jpegs[i % len(jpegs)])
                )


def write_bags(mcap: Path, folder: Path) -> tuple[Path, Path]:
    """The scans of ``mcap`` as a ROS 1 bag and a rosbag2 sqlite3 folder in ``folder``.

    Message by message: each CDR scan is decoded and serialised again in the other format
    (ROS 1 adds the header's ``seq``).
    """
    from rosbags.rosbag1 import Writer as Writer1
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2
    from rosbags.typesys import Stores, get_typestore

    ros2, ros1 = get_typestore(Stores.ROS2_HUMBLE), get_typestore(Stores.ROS1_NOETIC)
    with LogReader(mcap) as log:
        raws: list[RawMessage] = list(log.raw_messages("/scan"))
    bag, sql = folder / "bench.bag", folder / "bench_sqlite3"
    with Writer1(bag) as w1, Writer2(sql, version=9, storage_plugin=StoragePlugin.SQLITE3) as w2:
        c1 = w1.add_connection("/scan", raws[0].msgtype, typestore=ros1)
        c2 = w2.add_connection("/scan", raws[0].msgtype, typestore=ros2)
        for seq, raw in enumerate(raws):
            w2.write(c2, raw.log_time, raw.data)
            m = ros2.deserialize_cdr(raw.data, raw.msgtype)
            t = ros1.types
            header = t["std_msgs/msg/Header"](
                seq=seq,
                stamp=t["builtin_interfaces/msg/Time"](
                    sec=m.header.stamp.sec, nanosec=m.header.stamp.nanosec
                ),
                frame_id=m.header.frame_id,
            )
            fields = {k: getattr(m, k) for k in m.__dataclass_fields__ if k != "header"}
            m1 = t[raw.msgtype](header=header, **fields)
            w1.write(c1, raw.log_time, ros1.serialize_ros1(m1, raw.msgtype))
    return bag, sql


def best_rate(n: int, fn: Callable[[], int], repeat: int) -> tuple[float, float]:
    """(messages per second, seconds) of the fastest of ``repeat`` runs of ``fn``."""
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        got = fn()
        best = min(best, time.perf_counter() - t)
        assert got == n, f"read {got} messages, expected {n}"
    return n / best, best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scans", type=int, default=2000)
    parser.add_argument("--images", type=int, default=300)
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure; best is shown")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        t = time.perf_counter()
        write_log(path, args.scans, args.images)
        write_s = time.perf_counter() - t
        size_mb = path.stat().st_size / 1e6
        print(
            f"log: {args.scans} scans (360 beams), {args.images} JPEG 640x480; "
            f"{size_mb:.1f} MB written in {write_s:.2f} s"
        )

        bag, sql = write_bags(path, Path(tmp))

        def read_scans(log_path: Path) -> Callable[[], int]:
            def run() -> int:
                with LogReader(log_path) as log:
                    return sum(isinstance(v, LaserScan) for _, v in log.read("/scan"))

            return run

        scans = read_scans(path)

        def images() -> int:
            with LogReader(path) as log:
                return sum(isinstance(v, Image) for _, v in log.read("/camera/image/compressed"))

        with LogReader(path) as log:
            decoded = [v for _, v in log.read("/camera/image/compressed")]

        def bgr() -> int:
            # a fresh Image per run: .bgr is cached on the value
            return sum(
                Image(v.stamp_ns, v.frame_id, v.encoding, v.data).bgr.shape == (480, 640, 3)
                for v in decoded
            )

        rows = [
            ("read+decode scans -> LaserScan", args.scans, scans),
            ("read images -> Image", args.images, images),
            ("decode images -> BGR (.bgr)", args.images, bgr),
            ("ROS 1 bag: read+decode scans", args.scans, read_scans(bag)),
            ("sqlite3 bag: read+decode scans", args.scans, read_scans(sql)),
        ]
        for name, n, fn in rows:
            rate, secs = best_rate(n, fn, args.repeat)
            print(f"{name:34s} {rate:12,.0f} msg/s  ({n} in {secs:.3f} s)")
        print("target: scans >= 10,000 msg/s (MCAP, ROS 1 bag, sqlite3 bag)")
    bench_tf(args.repeat)


def _tf_tree() -> Any:
    """A robot's TF tree over an hour: map -> odom at 1 Hz, odom -> base_footprint at 50 Hz."""
    import math

    from occfuse.core.tf import TfTree
    from occfuse.types import Transform

    def q(yaw: float) -> tuple[float, float, float, float]:
        return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))

    trs = [
        Transform(0, "base_footprint", "base_link", (0.0, 0.0, 0.1), q(0.0), True),
        Transform(0, "base_link", "laser", (0.2, 0.0, 0.3), q(0.0), True),
    ]
    for i in range(3600 * 50):
        t = i * 20_000_000
        trs.append(Transform(t, "odom", "base_footprint", (i * 1e-3, 0.0, 0.0), q(i * 1e-4), False))
    for i in range(3600):
        trs.append(Transform(i * S, "map", "odom", (0.01 * i, 0.0, 0.0), q(1e-3 * i), False))
    return TfTree.from_transforms(trs)


def bench_tf(repeat: int) -> None:
    """TF lookups per second, vectorised and in a per-stamp loop."""
    tree = _tf_tree()
    rng = np.random.default_rng(0)
    stamps = np.sort(rng.integers(0, 3599 * S, 1_000_000))
    few = stamps[::1000]

    def vectorised() -> int:
        return int(tree.lookup("map", "laser", stamps)[1].sum())

    def loop() -> int:  # what build-grid does per laser scan (TfTrack.pose_at)
        return sum(tree.lookup_one("map", "laser", int(t)) is not None for t in few)

    fast, secs = best_rate(stamps.size, vectorised, repeat)
    slow, _ = best_rate(few.size, loop, repeat)
    name = "TF lookup map -> laser (4 links)"
    print(f"{name:34s} {fast:12,.0f} poses/s  ({stamps.size} in {secs:.3f} s)")
    print(f"{'  one stamp per call (per scan)':34s} {slow:12,.0f} poses/s")
    print("target: TF lookups >= 1,000,000 poses/s")


if __name__ == "__main__":
    main()
