"""The simulator's world file: geometry, floor, robot, sensors and faults, validated.

A world is YAML (documented in ``configs/worlds/README.md``) parsed into the frozen dataclasses
below with :func:`occfuse.config.parse_section`, so unknown keys and wrong types are errors that
name the key. :func:`faces` flattens walls and obstacles into one array of vertical faces (2-D
segments with a height, colour, surface and time window) that every sensor model casts against.
"""

from __future__ import annotations

import colorsys
import itertools
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from occfuse.config import load_yaml, parse_section
from occfuse.errors import ConfigError

Surface = Literal["matte", "smooth", "glass"]
Point = tuple[float, float]


@dataclass(frozen=True)
class Colour:
    """A colour given as RGB (0-255) or HSV (h, s, v in [0, 1]); exactly one of them."""

    rgb: tuple[float, float, float] | None = None
    hsv: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        if (self.rgb is None) == (self.hsv is None):
            raise ValueError("give a colour as exactly one of rgb or hsv")
        vals = self.rgb if self.rgb is not None else self.hsv
        top = 255.0 if self.rgb is not None else 1.0
        if vals is not None and not all(0.0 <= v <= top for v in vals):
            raise ValueError(f"colour values must lie in [0, {top:g}]")

    def bgr(self) -> tuple[float, float, float]:
        """The colour as OpenCV BGR, 0-255 floats."""
        if self.rgb is not None:
            r, g, b = self.rgb
        else:
            assert self.hsv is not None
            r, g, b = (255.0 * c for c in colorsys.hsv_to_rgb(*self.hsv))
        return (b, g, r)


@dataclass(frozen=True)
class Wall:
    """A wall: a polyline of vertical faces (open unless ``closed``)."""

    points: tuple[Point, ...]
    height: float = 2.5
    thickness: float = 0.1
    colour: Colour = field(default_factory=lambda: Colour(rgb=(220.0, 215.0, 200.0)))
    surface: Surface = "matte"
    closed: bool = False

    def __post_init__(self) -> None:
        if len(self.points) < 2:
            raise ValueError("a wall needs at least two points")
        if self.height <= 0 or self.thickness < 0:
            raise ValueError("wall height must be > 0 and thickness >= 0")


@dataclass(frozen=True)
class Obstacle:
    """A closed polygonal obstacle (a box, a column), optionally present only for a time window."""

    polygon: tuple[Point, ...]
    height: float = 0.5
    colour: Colour = field(default_factory=lambda: Colour(rgb=(150.0, 60.0, 40.0)))
    surface: Surface = "matte"
    present: tuple[float, float] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        if len(self.polygon) < 3:
            raise ValueError("an obstacle polygon needs at least three points")
        if self.height <= 0:
            raise ValueError("obstacle height must be > 0")


@dataclass(frozen=True)
class Floor:
    """The floor's appearance: base colour, carpet-like texture, lighting, shadows."""

    colour: Colour = field(default_factory=lambda: Colour(rgb=(120.0, 125.0, 135.0)))
    texture: float = 12.0  # std of the per-texel noise, 0-255 units
    texture_scale: float = 0.02  # texel size, m
    gradient: tuple[float, float] = (0.0, 0.0)  # brightness change per metre along x, y (fraction)
    exposure_jitter: float = 0.05  # std of the per-frame gain
    shadows: bool = True  # darken the floor next to obstacles

    def __post_init__(self) -> None:
        if self.texture < 0 or self.texture_scale <= 0 or self.exposure_jitter < 0:
            raise ValueError("floor texture must be >= 0, texture_scale > 0, jitter >= 0")


@dataclass(frozen=True)
class Robot:
    """A disc robot driving smoothly through waypoints, with optional stops."""

    start: tuple[float, float, float]  # x, y, yaw (rad)
    waypoints: tuple[Point, ...] = ()
    speed: float = 0.3  # m/s
    max_turn_rate: float = 0.8  # rad/s
    radius: float = 0.2  # m
    stops: tuple[float, ...] = ()  # seconds to stand still at each waypoint (or one for all)
    end_pause: float = 0.0  # seconds standing still after the last waypoint
    duration: float | None = None  # stop the log after this many seconds

    def __post_init__(self) -> None:
        if self.speed <= 0 or self.max_turn_rate <= 0 or self.radius <= 0:
            raise ValueError("robot speed, max_turn_rate and radius must be > 0")


@dataclass(frozen=True)
class Mount:
    """A sensor mounting on ``base_link``: position (m) and yaw (rad)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class LaserSpec:
    """A planar laser rangefinder (defaults: a SICK LMS 200)."""

    rate: float = 10.0
    mount: Mount = field(default_factory=lambda: Mount(0.1, 0.0, 0.3))
    fov_deg: float = 180.0
    step_deg: float = 1.0
    min_range: float = 0.05
    max_range: float = 8.0
    noise: float = 0.01  # m, std
    max_reading: Literal["inf", "range_max"] = "inf"
    topic: str = "/scan"
    frame_id: str = "laser"

    def __post_init__(self) -> None:
        if self.rate <= 0 or self.step_deg <= 0 or not 0 < self.fov_deg <= 360:
            raise ValueError("laser rate and step must be > 0 and fov in (0, 360]")
        if not 0 <= self.min_range < self.max_range or self.noise < 0:
            raise ValueError("laser needs 0 <= min_range < max_range and noise >= 0")


@dataclass(frozen=True)
class SonarSpec:
    """A ring of sonar transducers (defaults: a Pioneer / Polaroid 6500 ring)."""

    rate: float = 10.0
    count: int = 16
    ring_radius: float = 0.2
    height: float = 0.2
    first_angle_deg: float = 0.0
    beam_width_deg: float = 27.0
    min_range: float = 0.15
    max_range: float = 10.7
    noise: float = 0.01  # relative std
    rays: int = 15  # sub-rays sampling the cone
    crosstalk: float = 0.0  # probability of a spurious short reading
    topic: str = "/sonar"

    def __post_init__(self) -> None:
        if self.rate <= 0 or self.count < 1 or self.rays < 1 or self.beam_width_deg <= 0:
            raise ValueError("sonar rate, count, rays and beam width must be > 0")
        if not 0 <= self.min_range < self.max_range or not 0 <= self.crosstalk <= 1:
            raise ValueError("sonar needs 0 <= min_range < max_range and crosstalk in [0, 1]")


@dataclass(frozen=True)
class Distortion:
    """The paper's radial distortion and decentering (eq. 1-3), pixels; p's per px^2, px^4, px^6.

    Maps an observed pixel (u, v) to the corrected centred coordinates
    ``u' = (u - uc)(1 + p1 d + p2 d^2 + p3 d^3)``, ``d = (u - uc)^2 + (v - vc)^2``.
    ``uc``/``vc`` default to the image centre.
    """

    uc: float | None = None
    vc: float | None = None
    p1: float = 0.0
    p2: float = 0.0
    p3: float = 0.0


@dataclass(frozen=True)
class CameraSpec:
    """A monocular colour camera looking at the floor."""

    rate: float = 5.0
    width: int = 320
    height: int = 240
    fx: float = 260.0
    fy: float = 260.0
    cx: float | None = None
    cy: float | None = None
    mount: Mount = field(default_factory=lambda: Mount(0.1, 0.0, 0.75))
    pitch_deg: float = 30.0  # down from horizontal
    distortion: Distortion = field(default_factory=Distortion)
    jpeg_quality: int = 90
    topic: str = "/camera/image/compressed"
    info_topic: str = "/camera/camera_info"
    frame_id: str = "camera"

    def __post_init__(self) -> None:
        if self.rate <= 0 or self.width < 8 or self.height < 8 or self.fx <= 0 or self.fy <= 0:
            raise ValueError("camera rate, size and focal lengths must be positive")
        if not 0 < self.pitch_deg < 90 or not 1 <= self.jpeg_quality <= 100:
            raise ValueError("camera pitch must lie in (0, 90) deg and jpeg_quality in [1, 100]")


@dataclass(frozen=True)
class PoseSpec:
    """Ground-truth pose (``/pose``) and drifting odometry (``/odom``) rates and drift."""

    rate: float = 20.0
    odom_rate: float = 20.0
    odom_drift: tuple[float, float] = (0.02, 0.01)  # std of scale error (m/m) and yaw (rad/m)
    topic: str = "/pose"
    odom_topic: str = "/odom"


@dataclass(frozen=True)
class Sensors:
    """Which sensors the robot carries; ``null`` removes one."""

    laser: LaserSpec | None = field(default_factory=LaserSpec)
    sonar: SonarSpec | None = field(default_factory=SonarSpec)
    camera: CameraSpec | None = field(default_factory=CameraSpec)
    pose: PoseSpec = field(default_factory=PoseSpec)


@dataclass(frozen=True)
class Fault:
    """A sensor fault over a time window (seconds from the log's start)."""

    sensor: Literal["laser", "sonar", "camera"]
    kind: Literal["dropout", "max_range", "overexposed", "underexposed", "crosstalk"]
    start: float
    end: float

    def __post_init__(self) -> None:
        allowed = {
            "laser": {"dropout", "max_range"},
            "sonar": {"dropout", "crosstalk"},
            "camera": {"dropout", "overexposed", "underexposed"},
        }[self.sensor]
        if self.kind not in allowed:
            raise ValueError(f"fault {self.kind!r} does not apply to the {self.sensor}")
        if self.end <= self.start:
            raise ValueError("fault end must be after its start")


@dataclass(frozen=True)
class World:
    """A whole simulated world (see ``configs/worlds/README.md``)."""

    robot: Robot
    name: str = "world"
    walls: tuple[Wall, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    floor: Floor = field(default_factory=Floor)
    sensors: Sensors = field(default_factory=Sensors)
    faults: tuple[Fault, ...] = ()
    resolution: float = 0.05  # pattern grid, m
    bounds: tuple[float, float, float, float] | None = None  # xmin, ymin, xmax, ymax
    start_time: float = 1_700_000_000.0  # log start, Unix seconds

    def __post_init__(self) -> None:
        if not self.walls and not self.obstacles:
            raise ValueError("a world needs at least one wall or obstacle")
        if self.resolution <= 0:
            raise ValueError("resolution must be > 0")


def load_world(path: str | os.PathLike[str]) -> World:
    """Load and validate a world file.

    A world may start with ``extends: BASE.yaml`` (relative to the file): the base is loaded
    first and this file's keys override it, mappings merged key by key, lists replaced whole.
    """
    world = parse_section(World, _load_merged(Path(path), ()), "", path)
    check_world(world, str(path))
    return world


def _load_merged(path: Path, seen: tuple[Path, ...]) -> dict[str, Any]:
    data = load_yaml(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ConfigError("extends: expected a file name", path)
    try:
        base_path = (path.parent / base).resolve()
    except (OSError, RuntimeError, ValueError) as err:  # a NUL in the name, a symlink loop
        raise ConfigError(f"extends: {err}", path) from err
    if base_path in seen:
        raise ConfigError(f"extends: {base} includes itself", path)
    return _merge(_load_merged(base_path, (*seen, base_path)), data)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


@dataclass(frozen=True, eq=False)
class Faces:
    """All vertical faces of a world as arrays (n faces).

    ``seg`` (n, 4) x0, y0, x1, y1 in m; ``height`` (n,) m; ``bgr`` (n, 3) 0-255;
    ``surface`` (n,) int (0 matte, 1 smooth, 2 glass); ``t0``/``t1`` (n,) presence window in s
    (-inf/inf when always present); ``owner`` (n,) index of the wall or obstacle.
    """

    seg: np.ndarray
    height: np.ndarray
    bgr: np.ndarray
    surface: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    owner: np.ndarray

    def present(self, t: float) -> np.ndarray:
        """Mask of faces present at time ``t`` (s)."""
        return (self.t0 <= t) & (t < self.t1)


SURFACES = {"matte": 0, "smooth": 1, "glass": 2}


def faces(world: World) -> Faces:
    """Flatten the walls and obstacles of ``world`` into :class:`Faces`."""
    rows: list[tuple[float, ...]] = []
    for k, wall in enumerate(world.walls):
        pts = list(wall.points) + ([wall.points[0]] if wall.closed else [])
        for a, b in itertools.pairwise(pts):
            rows.append(
                (
                    *a,
                    *b,
                    wall.height,
                    *wall.colour.bgr(),
                    SURFACES[wall.surface],
                    -math.inf,
                    math.inf,
                    k,
                )
            )
    for k, ob in enumerate(world.obstacles, start=len(world.walls)):
        pts = [*list(ob.polygon), ob.polygon[0]]
        t0, t1 = ob.present if ob.present is not None else (-math.inf, math.inf)
        for a, b in itertools.pairwise(pts):
            rows.append((*a, *b, ob.height, *ob.colour.bgr(), SURFACES[ob.surface], t0, t1, k))
    arr = np.array(rows, dtype=float)
    return Faces(
        arr[:, 0:4],
        arr[:, 4],
        arr[:, 5:8],
        arr[:, 8].astype(int),
        arr[:, 9],
        arr[:, 10],
        arr[:, 11].astype(int),
    )


def world_bounds(world: World, margin: float = 0.5) -> tuple[float, float, float, float]:
    """The world's extent: ``bounds`` if given, else the geometry's box plus ``margin``."""
    if world.bounds is not None:
        return world.bounds
    f = faces(world)
    xs, ys = f.seg[:, [0, 2]], f.seg[:, [1, 3]]
    return (
        float(xs.min()) - margin,
        float(ys.min()) - margin,
        float(xs.max()) + margin,
        float(ys.max()) + margin,
    )


def check_world(world: World, source: str | None = None) -> None:
    """Checks across sections that a dataclass alone cannot make (robot inside bounds ...)."""
    xmin, ymin, xmax, ymax = world_bounds(world)
    x, y, _ = world.robot.start
    for px, py in [(x, y), *world.robot.waypoints]:
        if not (xmin <= px <= xmax and ymin <= py <= ymax):
            raise ConfigError(
                f"robot waypoint ({px}, {py}) lies outside the world bounds "
                f"[{xmin}, {ymin}, {xmax}, {ymax}]",
                source,
            )
