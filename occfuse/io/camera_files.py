"""Camera files: ``camera.yaml`` (the paper's parameters or a standard calibration), profiles.

``camera.yaml`` (written by ``occfuse calibrate``; every part optional until it is needed)::

    camera:
      width: 320
      height: 240
      distortion: {model: paper, uc: 159.5, vc: 119.5, p1: 8.0e-07, p2: 0.0, p3: 0.0}
      floor: {delta_u: 0.0, delta_v: -150.1, X: -0.866, Y: -260.0, xcam: 0.0, ycam: -0.333,
              alpha: 0.0, v_axis: down}
      calibration: {...}          # residuals of the fits that wrote it (informational)

A standard calibration instead of the paper's pattern and reference box (``distortion.model``
``plumb_bob`` or ``equidistant`` with ``K`` (9 numbers) and ``D``; or ``distortion: camera_info``
to take ``K``, ``D`` from the log's ``CameraInfo``) needs the mounting, from which the floor
parameters follow (no roll)::

    camera:
      distortion: {model: plumb_bob, K: [260, 0, 159.5, 0, 260, 119.5, 0, 0, 1], D: [...]}
      mount: {x: 0.1, y: 0.0, z: 0.75, yaw: 0.0, pitch_deg: 30.0}   # z: height above the floor

A ROS ``camera_calibration`` YAML (``image_width``, ``camera_matrix``, ``distortion_model``,
``distortion_coefficients``) is accepted as it is, with a top-level ``mount:`` added; so is a
sample log's ``*.truth.yaml`` (its ``camera`` section).

``profile.npz``: ``f``, ``o`` (int64, 20×20×20, eq. 13), ``gaussian`` (h_r, s_r, v_r, σ of eq.
11-12, float64 (4,)) and ``meta`` (JSON); loaded with ``allow_pickle=False``.
"""

from __future__ import annotations

import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from occfuse.config import yaml_dump, yaml_load, yaml_problem
from occfuse.core.sensors.camera.geometry import (
    CameraGeometry,
    Distortion,
    FloorParams,
    OpenCVDistortion,
    PaperDistortion,
    floor_from_pinhole,
)
from occfuse.core.sensors.camera.profiles import GaussianProfile, HistogramProfile
from occfuse.errors import ConfigError
from occfuse.io.atomic import write_bytes_atomic, write_text_atomic
from occfuse.types import CameraInfo

FLOOR_KEYS = ("delta_u", "delta_v", "X", "Y", "xcam", "ycam", "alpha")


@dataclass(frozen=True)
class Mount:
    """The camera on ``base_link``: x, y, height z (m), yaw (rad), pitch down (rad)."""

    x: float
    y: float
    z: float
    yaw: float
    pitch: float


@dataclass
class CameraFile:
    """What a ``camera.yaml`` says; :meth:`geometry` resolves it to a :class:`CameraGeometry`."""

    width: int | None = None
    height: int | None = None
    distortion: Distortion | None = None
    from_camera_info: bool = False
    floor: FloorParams | None = None
    mount: Mount | None = None
    calibration: dict[str, Any] = field(default_factory=dict)

    def with_camera_info(self, info: CameraInfo) -> CameraFile:
        """A copy taking size, ``K`` and ``D`` from a ``CameraInfo`` message."""
        model = (
            "equidistant" if info.distortion_model in ("equidistant", "fisheye") else ("plumb_bob")
        )
        dist = OpenCVDistortion(_k_tuple(info.k), tuple(float(v) for v in info.d), model)
        return CameraFile(
            info.width, info.height, dist, False, self.floor, self.mount, dict(self.calibration)
        )

    def geometry(self, path: str | os.PathLike[str] | None = None) -> CameraGeometry:
        """The camera's geometry; the floor from ``floor`` or from ``mount`` and ``K``.

        Raises
        ------
        ConfigError
            Something needed is missing.
        """
        if self.from_camera_info:
            raise ConfigError(
                "the camera's intrinsics come from the log's CameraInfo",
                path,
                "read them with the stage functions of occfuse.camera_stage",
            )
        if self.width is None or self.height is None or self.distortion is None:
            raise ConfigError(
                "camera.yaml has no image size or distortion",
                path,
                "run occfuse calibrate distortion, or give K and D",
            )
        floor = self.floor
        if floor is None:
            if self.mount is None or not isinstance(self.distortion, OpenCVDistortion):
                raise ConfigError(
                    "camera.yaml has no floor parameters",
                    path,
                    "run occfuse calibrate ground, or give K, D and mount",
                )
            k, m = self.distortion.k, self.mount
            if not (k[0][0] > 0 and k[1][1] > 0):  # (NaN fails too)
                raise ConfigError(
                    f"camera.yaml's K has no positive focal length (fx {k[0][0]}, fy {k[1][1]})",
                    path,
                    "run occfuse calibrate distortion, or give the calibrated K",
                )
            floor = floor_from_pinhole(
                k[0][0],
                k[1][1],
                k[0][2],
                k[1][2],
                self.distortion.centre,
                m.z,
                m.pitch,
                m.x,
                m.y,
                m.yaw,
            )
        return CameraGeometry(int(self.width), int(self.height), self.distortion, floor)


def _k_tuple(k: Any) -> tuple[tuple[float, float, float], ...]:
    a = np.asarray(k, float).reshape(3, 3)
    return tuple((float(row[0]), float(row[1]), float(row[2])) for row in a)


def _num(d: dict[str, Any], key: str, where: str, path: Any, default: float | None = None) -> float:
    if key not in d:
        if default is not None:
            return default
        raise ConfigError(f"missing key {where}.{key}", path)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{where}.{key} must be a finite number, got {v!r}", path)
    return float(v)


def _distortion(d: Any, width: int | None, height: int | None, path: Any) -> Distortion | None:
    if d is None:
        return None
    if not isinstance(d, dict):
        raise ConfigError("camera.distortion must be a mapping or 'camera_info'", path)
    model = d.get("model", "paper")
    if model == "paper":
        uc = _num(d, "uc", "camera.distortion", path, None if width is None else (width - 1) / 2)
        vc = _num(d, "vc", "camera.distortion", path, None if height is None else (height - 1) / 2)
        return PaperDistortion(
            uc, vc, *(_num(d, k, "camera.distortion", path, 0.0) for k in ("p1", "p2", "p3"))
        )
    if model in ("plumb_bob", "rational_polynomial", "equidistant"):
        try:
            k = _k_tuple(d["K"])
            dd = tuple(float(v) for v in d.get("D", []))
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError("camera.distortion needs K (9 numbers) and D", path) from err
        return OpenCVDistortion(k, dd, "equidistant" if model == "equidistant" else "plumb_bob")
    raise ConfigError(
        f"unknown camera.distortion.model {model!r}", path, "use paper, plumb_bob or equidistant"
    )


def _mount(m: Any, path: Any) -> Mount | None:
    if m is None:
        return None
    if not isinstance(m, dict):
        raise ConfigError("camera.mount must be a mapping", path)
    if "pitch_deg" in m:
        pitch = math.radians(_num(m, "pitch_deg", "camera.mount", path))
    else:
        pitch = _num(m, "pitch", "camera.mount", path)
    return Mount(
        _num(m, "x", "camera.mount", path, 0.0),
        _num(m, "y", "camera.mount", path, 0.0),
        _num(m, "z", "camera.mount", path),
        _num(m, "yaw", "camera.mount", path, 0.0),
        pitch,
    )


def parse_camera(doc: dict[str, Any], path: Any = None) -> CameraFile:
    """A :class:`CameraFile` from a parsed YAML mapping (any of the accepted forms)."""
    if "camera_matrix" in doc:  # ROS camera_calibration YAML
        try:
            k = doc["camera_matrix"]["data"]
            dd = doc.get("distortion_coefficients", {}).get("data", [])
            w, h = int(doc["image_width"]), int(doc["image_height"])
        except (KeyError, TypeError, ValueError) as err:
            raise ConfigError(f"camera_calibration YAML: {err}", path) from err
        model = doc.get("distortion_model", "plumb_bob")
        dist = _distortion({"model": model, "K": k, "D": dd}, w, h, path)
        return CameraFile(w, h, dist, False, None, _mount(doc.get("mount"), path))
    cam = doc.get("camera")
    if not isinstance(cam, dict):
        raise ConfigError("no camera section", path, "see occfuse calibrate --help")
    width, height = cam.get("width"), cam.get("height")
    if "paper" in cam:  # a sample log's truth file
        p = cam["paper"]
        floor = FloorParams(*(_num(p, k, "camera.paper", path) for k in FLOOR_KEYS))
        dist = PaperDistortion(
            *(_num(cam, k, "camera", path) for k in ("uc", "vc", "p1", "p2", "p3"))
        )
        if width is None or height is None:
            raise ConfigError("camera truth file without width and height", path)
        return CameraFile(int(width), int(height), dist, False, floor)
    raw = cam.get("distortion")
    from_info = raw == "camera_info"
    cam_dist = None if from_info else _distortion(raw, width, height, path)
    cam_floor: FloorParams | None = None
    if cam.get("floor") is not None:
        f = cam["floor"]
        if f.get("v_axis", "down") != "down":
            raise ConfigError("camera.floor.v_axis must be 'down' (the image row axis)", path)
        cam_floor = FloorParams(*(_num(f, k, "camera.floor", path) for k in FLOOR_KEYS))
    return CameraFile(
        None if width is None else int(width),
        None if height is None else int(height),
        cam_dist,
        from_info,
        cam_floor,
        _mount(cam.get("mount"), path),
        dict(cam.get("calibration") or {}),
    )


def load_camera(path: str | os.PathLike[str]) -> CameraFile:
    """Read a camera file (see the module docstring)."""
    p = Path(path)
    try:
        doc = yaml_load(p.read_text(encoding="utf-8"))
    except FileNotFoundError as err:
        raise ConfigError("no such file", p, "check the --camera path") from err
    except RecursionError as err:  # PyYAML composes nested collections recursively
        raise ConfigError("camera file nested too deeply", p) from err
    except yaml.YAMLError as err:
        raise ConfigError(f"cannot read camera file: {yaml_problem(err)}", p) from err
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"cannot read camera file: {err}", p) from err
    if not isinstance(doc, dict):
        raise ConfigError("camera file is not a mapping", p)
    return parse_camera(doc, p)


def camera_doc(cf: CameraFile) -> dict[str, Any]:
    """The YAML mapping of a :class:`CameraFile` (plain floats)."""
    cam: dict[str, Any] = {}
    if cf.width is not None:
        cam["width"], cam["height"] = int(cf.width), int(cf.height or 0)
    if isinstance(cf.distortion, PaperDistortion):
        d = cf.distortion
        cam["distortion"] = {
            "model": "paper",
            "uc": float(d.uc),
            "vc": float(d.vc),
            "p1": float(d.p1),
            "p2": float(d.p2),
            "p3": float(d.p3),
        }
    elif isinstance(cf.distortion, OpenCVDistortion):
        d2 = cf.distortion
        cam["distortion"] = {
            "model": d2.model,
            "K": [float(v) for row in d2.k for v in row],
            "D": [float(v) for v in d2.d],
        }
    elif cf.from_camera_info:
        cam["distortion"] = "camera_info"
    if cf.floor is not None:
        cam["floor"] = {k: float(getattr(cf.floor, k)) for k in FLOOR_KEYS}
        cam["floor"]["v_axis"] = "down"
    if cf.mount is not None:
        m = cf.mount
        cam["mount"] = {
            "x": m.x,
            "y": m.y,
            "z": m.z,
            "yaw": m.yaw,
            "pitch_deg": math.degrees(m.pitch),
        }
    if cf.calibration:
        cam["calibration"] = _plain(cf.calibration)
    return {"camera": cam}


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def save_camera(path: str | os.PathLike[str], cf: CameraFile, overwrite: bool = False) -> None:
    """Write ``camera.yaml`` atomically."""
    text = "# occfuse camera: the paper's eq. 1-7 parameters (image v axis down)\n"
    text += yaml_dump(camera_doc(cf))
    write_text_atomic(path, text, overwrite)


@dataclass(frozen=True, eq=False)
class ProfileFile:
    """A ``profile.npz``: the learned histograms and the Gaussian floor colour."""

    histogram: HistogramProfile
    gaussian: GaussianProfile | None
    meta: dict[str, Any] = field(default_factory=dict)


def save_profile(path: str | os.PathLike[str], prof: ProfileFile, overwrite: bool = False) -> None:
    """Write ``profile.npz`` atomically."""
    g = prof.gaussian
    arrays = {
        "f": prof.histogram.f.astype(np.int64),
        "o": prof.histogram.o.astype(np.int64),
        "gaussian": np.array([] if g is None else [g.h_r, g.s_r, g.v_r, g.sigma], float),
        "meta": np.array(json.dumps(_plain(prof.meta))),
    }
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    write_bytes_atomic(path, buf.getvalue(), overwrite)


def load_profile(path: str | os.PathLike[str]) -> ProfileFile:
    """Read ``profile.npz``."""
    p = Path(path)
    try:
        with np.load(p, allow_pickle=False) as z:
            f, o, g = z["f"], z["o"], z["gaussian"]
            meta = json.loads(str(z["meta"])) if "meta" in z else {}
    except FileNotFoundError as err:
        raise ConfigError("no such file", p, "check the --profile path") from err
    except (OSError, KeyError, ValueError, RecursionError) as err:
        raise ConfigError(
            f"not a profile.npz: {err}", p, "make one with occfuse calibrate profile"
        ) from err
    try:
        hist = HistogramProfile(f.astype(np.int64), o.astype(np.int64))
        gauss = GaussianProfile(*(float(v) for v in g)) if g.size == 4 else None
    except (ValueError, TypeError) as err:
        raise ConfigError(f"invalid profile: {err}", p) from err
    return ProfileFile(hist, gauss, meta)
