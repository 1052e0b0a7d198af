"""Benchmark: reading and decoding a log of laser scans and JPEG images.

Writes (to a temporary folder) a log of 2,000 LaserScans of 360 beams and 300 JPEG images of
640x480 made with OpenCV from a synthetic textured image, then prints messages per second for

* reading and decoding the scans (``LogReader.read("/scan")`` to LaserScan values),
* reading the images (to Image values, still compressed),
* decoding the images to BGR (``Image.bgr``).

Measures and prints; never fails on time. Target: scans >= 10,000 msg/s.

Run: ``PYTHONPATH=. python bench/read_log.py [--scans N] [--images N] [--repeat R]``
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from occfuse.io.log_writer import LogWriter
from occfuse.io.logs import LogReader
from occfuse.types import Image, LaserScan

T0 = 1_700_000_000_000_000_000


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

        def scans() -> int:
            with LogReader(path) as log:
                return sum(isinstance(v, LaserScan) for _, v in log.read("/scan"))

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
        ]
        for name, n, fn in rows:
            rate, secs = best_rate(n, fn, args.repeat)
            print(f"{name:34s} {rate:12,.0f} msg/s  ({n} in {secs:.3f} s)")
        print("target: scans >= 10,000 msg/s")


if __name__ == "__main__":
    main()
