"""Camera benchmark: frames/s from JPEG bytes to grid update, for 320x240 and 640x480 images.

Per frame: ``cv2.imdecode`` of the JPEG, HSV and the profile look-up (eq. 11-13) on the rows
below the lookup's first row, the pixel -> cell average (the precomputed sparse lookup), the
beams' post-processing (eq. 14-15) and the range model (eq. 16-17) into a log-odds grid. The
frames are those of ``sample_logs/low_obstacles.mcap`` (re-encoded at 640x480 for the large
size, with the intrinsics scaled). One core: run as ``OMP_NUM_THREADS=1 python bench/camera.py``.
Prints figures; never fails on time.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from occfuse.core.grid import GridSpec  # noqa: E402
from occfuse.core.mapping import LogOddsMap  # noqa: E402
from occfuse.core.sensors.camera.geometry import (  # noqa: E402
    CameraGeometry,
    PaperDistortion,
    floor_from_pinhole,
)
from occfuse.core.sensors.camera.pipeline import make_pipeline  # noqa: E402
from occfuse.core.sensors.camera.profiles import GaussianProfile  # noqa: E402
from occfuse.io.logs import LogReader  # noqa: E402
from occfuse.types import Image  # noqa: E402


def geometry(scale: int) -> CameraGeometry:
    """The sample camera (fx = fy = 260 at 320x240, 0.75 m, 30 deg down), scaled."""
    w, h, f = 320 * scale, 240 * scale, 260.0 * scale
    cx, cy = (w - 1) / 2, (h - 1) / 2
    floor = floor_from_pinhole(f, f, cx, cy, (cx, cy), 0.75, np.radians(30.0), 0.1, 0.0, 0.0)
    return CameraGeometry(w, h, PaperDistortion(cx, cy, 8e-7 / scale**2), floor)


def main() -> None:
    cv2.setNumThreads(1)
    reader = LogReader(ROOT / "sample_logs" / "low_obstacles.mcap")
    frames = [m for _, m in reader.read("/camera/image/compressed") if isinstance(m, Image)][:120]
    profile = GaussianProfile(0.61, 0.30, 0.55, 0.1)
    for scale in (1, 2):
        geom = geometry(scale)
        t0 = time.perf_counter()
        pipe = make_pipeline(geom, profile, 0.05, 5.0)
        setup = time.perf_counter() - t0
        jpegs = [
            f.data
            if scale == 1
            else cv2.imencode(
                ".jpg", cv2.resize(f.bgr, (geom.width, geom.height)), [cv2.IMWRITE_JPEG_QUALITY, 90]
            )[1].tobytes()
            for f in frames
        ]
        grid = LogOddsMap(GridSpec((-6.0, -6.0), 0.05, (240, 240)))
        poses = [(0.1 * (i % 20) - 1.0, 0.05 * (i % 7), 0.1 * i) for i in range(len(jpegs))]
        t_dec = t_all = 0.0
        for _ in range(2):
            for data, pose in zip(jpegs, poses, strict=True):
                t0 = time.perf_counter()
                bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
                t1 = time.perf_counter()
                pipe.integrate(grid, bgr, pose)
                t2 = time.perf_counter()
                t_dec += t1 - t0
                t_all += t2 - t0
        n = 2 * len(jpegs)
        print(
            f"{geom.width}x{geom.height}: {n / t_all:6.1f} frames/s "
            f"(decode {1e3 * t_dec / n:.2f} ms, rest {1e3 * (t_all - t_dec) / n:.2f} ms per "
            f"frame; lookup built once in {setup:.2f} s, {pipe.lookup.matrix.shape[1]} pixels "
            f"used, {len(pipe.lookup.beam_angles)} beams)"
        )


if __name__ == "__main__":
    main()
