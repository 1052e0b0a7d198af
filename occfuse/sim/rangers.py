"""Range sensors of the simulator: a planar laser and a sonar ring, failing as real ones do.

Laser: exact ray casts against the vertical faces that reach above its scan plane (so it never
sees obstacles lower than the plane) and are not glass, plus Gaussian range noise; beams that hit
nothing within range read ``inf`` or ``range_max``.

Sonar: each transducer returns the nearest surface point anywhere inside its cone (so a doorway
narrower than the cone reads closed: the echo comes from the door frame). The cone is sampled
with sub-rays, plus the exact perpendicular foot and the end points of each face, so the nearest
point is found exactly. A face counts where the cone's lower edge still reaches its top. Smooth
faces reflect specularly: they echo only while the transducer's axis is within half the beam
width of their normal, so a wall seen obliquely gives a dropout (max range). Glass echoes.
Range noise is relative; crosstalk replaces a reading by a spurious shorter one.
"""

from __future__ import annotations

import math

import numpy as np

from occfuse.sim.world import Faces, LaserSpec, SonarSpec

GLASS = 2
SMOOTH = 1


def ray_face_distances(origins: np.ndarray, angles: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Distance along each ray to each segment, ``inf`` where it misses.

    ``origins`` (n, 2) m, ``angles`` (n,) rad, ``seg`` (m, 4); returns (n, m) float64.
    """
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)[:, None, :]
    p = seg[None, :, :2]
    e = seg[None, :, 2:] - p
    w = p - origins[:, None, :]
    denom = d[..., 0] * e[..., 1] - d[..., 1] * e[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[..., 1] - w[..., 1] * e[..., 0]) / denom
        s = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]) / denom
    ok = (np.abs(denom) > 1e-12) & (t > 1e-9) & (s >= 0.0) & (s <= 1.0)
    return np.where(ok, t, np.inf)


def laser_scan(
    spec: LaserSpec,
    pose: np.ndarray,
    faces: Faces,
    present: np.ndarray,
    rng: np.random.Generator,
    blind: bool = False,
) -> np.ndarray:
    """One scan's ranges (float32, beams from -fov/2 to +fov/2) from the laser at ``pose``.

    ``pose`` is the laser's (x, y, yaw) in the world; ``blind`` makes every beam read max range
    (the max-range fault).
    """
    n = laser_beam_count(spec)
    rel = math.radians(-spec.fov_deg / 2.0) + math.radians(spec.step_deg) * np.arange(n)
    no_hit = np.inf if spec.max_reading == "inf" else spec.max_range
    if blind:
        return np.full(n, no_hit, np.float32)
    use = present & (faces.height > spec.mount.z) & (faces.surface != GLASS)
    t = ray_face_distances(np.repeat(pose[None, :2], n, 0), rel + pose[2], faces.seg[use])
    r = t.min(axis=1) if t.shape[1] else np.full(n, np.inf)
    r = r + rng.normal(0.0, spec.noise, n)
    r = np.where((r <= spec.max_range) & np.isfinite(r), np.maximum(r, spec.min_range), no_hit)
    return r.astype(np.float32)


def laser_beam_count(spec: LaserSpec) -> int:
    """Beams per scan."""
    return round(spec.fov_deg / spec.step_deg) + (0 if spec.fov_deg >= 360 else 1)


def sonar_axes(spec: SonarSpec) -> np.ndarray:
    """Transducer axis angles on the robot, rad, shape (count,)."""
    return math.radians(spec.first_angle_deg) + 2.0 * math.pi * np.arange(spec.count) / spec.count


def sonar_ring(
    spec: SonarSpec,
    robot: np.ndarray,
    faces: Faces,
    present: np.ndarray,
    rng: np.random.Generator,
    crosstalk: float | None = None,
) -> np.ndarray:
    """Ranges of all transducers (count,) for the robot at ``robot`` (x, y, yaw); no echo -> max."""
    axes = sonar_axes(spec) + robot[2]
    org = robot[None, :2] + spec.ring_radius * np.stack([np.cos(axes), np.sin(axes)], 1)
    half = math.radians(spec.beam_width_deg) / 2.0
    use = present
    seg, height, surface = faces.seg[use], faces.height[use], faces.surface[use]
    cand = _cone_candidates(org, axes, half, seg, spec.rays)  # (k, m, c) distances, bearings
    dist, bear = cand
    inside = np.abs(bear) <= half + 1e-9
    reach = height[None, :, None] >= spec.height - dist * math.tan(half)
    normal_inc = _axis_incidence(org, axes, seg)  # (k, m)
    specular_ok = (surface[None, :] != SMOOTH) | (normal_inc <= half)
    valid = inside & reach & specular_ok[:, :, None] & np.isfinite(dist)
    r = np.full(spec.count, np.inf)
    if seg.shape[0]:
        r = np.where(valid, dist, np.inf).min(axis=(1, 2))
    r = r * (1.0 + rng.normal(0.0, spec.noise, spec.count))
    seen = np.isfinite(r) & (r < spec.max_range)
    r = np.where(seen, np.maximum(r, spec.min_range), spec.max_range)
    p = spec.crosstalk if crosstalk is None else crosstalk
    if p > 0:
        hit = rng.random(spec.count) < p
        r = np.where(hit, rng.uniform(spec.min_range, np.maximum(r, spec.min_range + 1e-3)), r)
    return r


def _cone_candidates(
    org: np.ndarray, axes: np.ndarray, half: float, seg: np.ndarray, rays: int = 15
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate nearest points of each face in each cone: sub-ray hits, foot and end points.

    Returns distances and bearings relative to the axis, both (k, m, rays + 3).
    """
    k = org.shape[0]
    sub = np.linspace(-half, half, rays)
    ang = (axes[:, None] + sub[None, :]).ravel()
    t = ray_face_distances(np.repeat(org, rays, 0), ang, seg).reshape(k, rays, -1)
    dist_rays = np.transpose(t, (0, 2, 1))
    bear_rays = np.broadcast_to(sub[None, None, :], dist_rays.shape)
    pts = [seg[:, :2], seg[:, 2:], _feet(org, seg)]
    dists, bears = [dist_rays], [bear_rays]
    for p in pts:
        v = (p if p.ndim == 3 else p[None, :, :]) - org[:, None, :]
        dd = np.hypot(v[..., 0], v[..., 1])
        bb = np.arctan2(v[..., 1], v[..., 0]) - axes[:, None]
        bb = (bb + math.pi) % (2.0 * math.pi) - math.pi
        dists.append(dd[..., None])
        bears.append(bb[..., None])
    return np.concatenate(dists, axis=2), np.concatenate(bears, axis=2)


def _feet(org: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """The perpendicular foot of each origin on each segment, clamped to the segment (k, m, 2)."""
    a, e = seg[None, :, :2], seg[None, :, 2:] - seg[None, :, :2]
    w = org[:, None, :] - a
    s = np.clip((w * e).sum(-1) / np.maximum((e * e).sum(-1), 1e-12), 0.0, 1.0)
    return a + s[..., None] * e


def _axis_incidence(org: np.ndarray, axes: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """Angle between each transducer axis and each face's normal, rad in [0, pi/2], (k, m)."""
    e = seg[:, 2:] - seg[:, :2]
    nrm = np.stack([-e[:, 1], e[:, 0]], 1) / np.maximum(np.hypot(e[:, 0], e[:, 1]), 1e-12)[:, None]
    d = np.stack([np.cos(axes), np.sin(axes)], 1)
    c = np.abs(d @ nrm.T)
    return np.arccos(np.clip(c, 0.0, 1.0))
