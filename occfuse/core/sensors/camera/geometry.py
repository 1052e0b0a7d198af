"""Camera to floor: distortion (eq. 1-3), inverse perspective (eq. 4-7), the pixel/cell lookup.

Conventions (those of :mod:`occfuse.sim.camera`, which the sample logs were made with)
-------------------------------------------------------------------------------------
- Pixel ``(u, v)`` = (column, row) of a pixel's centre; the image ``v`` axis points **down**.
- Eq. 1-3 map an *observed* pixel to the corrected coordinates ``(u', v')`` relative to the
  distortion centre ``(uc, vc)``: the ideal pixel is ``(uc + u', vc + v')``. ``p1 > 0`` is
  barrel distortion.
- Eq. 4-5 with the v axis down: the floor is where ``v' - Δv > 0`` (below the horizon row
  ``v' = Δv``) and X, Y come out *negative*. The paper has ``v' - Δv < 0`` with X, Y > 0,
  i.e. v measured upwards; both are the same equations with ``(v', Δv, X, Y) -> -(v', Δv, X, Y)``.
  The code never relies on the sign: a pixel is on the floor where ``-Y / (v' - Δv) > 0``
  (strictly: the horizon row itself is masked, never divided by zero).
- The paper's robot frame is x right, y forward; occfuse's is REP-103 (x forward, y left). The
  one mapping between them is :func:`paper_to_base` (with its inverse :func:`base_to_paper`),
  equivalent to the paper's eq. 6-7 with the robot heading ``ωrob = yaw - π/2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

if TYPE_CHECKING:
    from collections.abc import Callable

    from scipy import sparse

# ---- distortion (eq. 1-3) ------------------------------------------------------------------


@dataclass(frozen=True)
class PaperDistortion:
    """The paper's radial distortion and decentering, eq. 1-3 (undistorting direction, px)."""

    uc: float
    vc: float
    p1: float = 0.0
    p2: float = 0.0
    p3: float = 0.0

    @property
    def centre(self) -> tuple[float, float]:
        """``(uc, vc)``: the origin of the corrected coordinates ``(u', v')``."""
        return self.uc, self.vc

    def corrected(self, uv: np.ndarray) -> np.ndarray:
        """Eq. 1-3: observed pixels (n, 2) -> ``(u', v')`` (n, 2), relative to ``(uc, vc)``."""
        rel = np.asarray(uv, float) - (self.uc, self.vc)
        d = np.sum(rel * rel, axis=-1, keepdims=True)
        return rel * (1.0 + d * (self.p1 + d * (self.p2 + d * self.p3)))

    def radial(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Corrected radius ``g(r) = r (1 + p1 r² + p2 r⁴ + p3 r⁶)`` and ``g'(r)``."""
        s = np.asarray(r, float) ** 2
        g = np.sqrt(s) * (1 + s * (self.p1 + s * (self.p2 + s * self.p3)))
        return g, 1 + s * (3 * self.p1 + s * (5 * self.p2 + s * 7 * self.p3))

    def distort(self, ideal: np.ndarray, r_max: float = 1e4) -> np.ndarray:
        """Inverse of eq. 1-3: ideal pixels (n, 2) -> observed pixels; NaN past ``g(r_max)``.

        Newton's method on ``g(r) = |ideal - centre|`` kept inside a bisection bracket; g must
        be monotone on ``[0, r_max]`` (see :func:`monotone_radius`).
        """
        rel = np.asarray(ideal, float).reshape(-1, 2) - (self.uc, self.vc)
        target = np.hypot(rel[:, 0], rel[:, 1])
        if not (self.p1 or self.p2 or self.p3):
            return rel + np.array([self.uc, self.vc])
        r_max = min(r_max, monotone_radius(self, r_max))
        ok = target <= self.radial(np.array(r_max))[0]
        lo, hi = np.zeros_like(target), np.full_like(target, r_max)
        r = np.minimum(target, r_max)
        for _ in range(60):
            g, gp = self.radial(r)
            f = g - target
            lo, hi = np.where(f < 0, r, lo), np.where(f > 0, r, hi)
            step = r - f / np.where(gp > 0, gp, 1.0)
            r = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
            if np.all(np.abs(f[ok]) <= 1e-10 * (1.0 + target[ok])):
                break
        scale = np.divide(r, target, out=np.ones_like(r), where=target > 0)
        out = rel * scale[:, None] + (self.uc, self.vc)
        out[~ok] = np.nan
        return out


def monotone_radius(dist: PaperDistortion, r_max: float) -> float:
    """The largest radius <= ``r_max`` up to which ``g`` of eq. 1-3 is increasing (g' > 0)."""
    r = np.linspace(0.0, r_max, 4001)
    bad = np.flatnonzero(dist.radial(r)[1] <= 0)
    return float(r_max if bad.size == 0 else r[max(bad[0] - 1, 0)])


@dataclass(frozen=True)
class OpenCVDistortion:
    """A standard (OpenCV / ROS ``CameraInfo``) calibration: ``K`` and ``D``.

    ``model`` is ``plumb_bob`` (k1, k2, p1, p2[, k3 ...]) or ``equidistant`` (k1..k4). The
    corrected coordinates are the ideal pixel relative to the principal point, so that with
    :func:`floor_from_pinhole` ``Δu = 0``.
    """

    k: tuple[tuple[float, float, float], ...]
    d: tuple[float, ...]
    model: str = "plumb_bob"

    @property
    def centre(self) -> tuple[float, float]:
        """The principal point ``(cx, cy)``."""
        return self.k[0][2], self.k[1][2]

    def _kd(self) -> tuple[np.ndarray, np.ndarray]:
        return np.array(self.k, float), np.array(self.d, float)

    def corrected(self, uv: np.ndarray) -> np.ndarray:
        """Observed pixels (n, 2) -> ideal pixels minus the principal point."""
        k, d = self._kd()
        pts = np.asarray(uv, np.float64).reshape(-1, 1, 2)
        if self.model == "equidistant":
            ideal = cv2.fisheye.undistortPoints(pts, k, d[:4], P=k)
        else:
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
            ideal = (
                cv2.undistortPointsIter(pts, k, d, None, k, crit)
                if hasattr(cv2, "undistortPointsIter")
                else cv2.undistortPoints(pts, k, d, None, k, None, crit)
            )
        return ideal.reshape(-1, 2) - self.centre

    def distort(self, ideal: np.ndarray, r_max: float = 1e4) -> np.ndarray:
        """Ideal pixels (n, 2) -> observed pixels."""
        k, d = self._kd()
        n = (np.asarray(ideal, float).reshape(-1, 2) - self.centre) / (k[0, 0], k[1, 1])
        pts = np.column_stack([n, np.ones(len(n))]).reshape(-1, 1, 3)
        if self.model == "equidistant":
            out = cv2.fisheye.distortPoints(n.reshape(-1, 1, 2), k, d[:4])
        else:
            out, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), k, d)
        return out.reshape(-1, 2)


Distortion = PaperDistortion | OpenCVDistortion

# ---- inverse perspective (eq. 4-7) ---------------------------------------------------------


@dataclass(frozen=True)
class FloorParams:
    """The paper's floor parameters of eq. 4-7 (v axis down: X, Y < 0 for a real camera).

    ``delta_u``, ``delta_v`` px; ``X``, ``Y`` m (Y in m·px); ``xcam``, ``ycam`` m in the
    paper's robot frame (x right, y forward) rotated by ``-alpha``; ``alpha`` the camera yaw (rad).
    """

    delta_u: float
    delta_v: float
    X: float
    Y: float
    xcam: float
    ycam: float
    alpha: float


def image_to_paper(
    up: np.ndarray, vp: np.ndarray, fp: FloorParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 4-5: corrected pixels -> ``(x0, y0)`` in the camera-aligned paper frame, and validity.

    Valid (on the floor) where ``-Y / (v' - Δv) > 0``; at and above the horizon the outputs are NaN.
    """
    den = np.asarray(vp, float) - fp.delta_v
    valid = -fp.Y * den > 0
    safe = np.where(valid, den, np.nan)
    x0 = -(np.asarray(up, float) - fp.delta_u) * fp.X / safe + fp.xcam
    y0 = -fp.Y / safe + fp.ycam
    return x0, y0, valid


def paper_to_image(
    x0: np.ndarray, y0: np.ndarray, fp: FloorParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of eq. 4-5: floor ``(x0, y0)`` -> corrected ``(u', v')``; valid in front."""
    dy = np.asarray(y0, float) - fp.ycam
    with np.errstate(divide="ignore", invalid="ignore"):
        den = -fp.Y / dy
    valid = np.isfinite(den) & (-fp.Y * den > 0)
    den = np.where(valid, den, np.nan)
    return fp.delta_u - (np.asarray(x0, float) - fp.xcam) * den / fp.X, den + fp.delta_v, valid


def paper_to_base(x0: np.ndarray, y0: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """THE paper -> REP-103 mapping: ``(x0, y0)`` of eq. 4-5 -> ``base_link`` (x fwd, y left).

    Eq. 6-7 with the paper's heading ``ωrob = yaw - π/2`` (its y axis is the robot's forward)
    are ``R(yaw) @ paper_to_base(x0, y0, α) + (xrob, yrob)``: forward = y0 and left = -x0,
    rotated by the camera yaw α.
    """
    ca, sa = math.cos(alpha), math.sin(alpha)
    return x0 * sa + y0 * ca, -x0 * ca + y0 * sa


def base_to_paper(xb: np.ndarray, yb: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`paper_to_base`."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    return xb * sa - yb * ca, xb * ca + yb * sa


def base_to_world(
    xb: np.ndarray, yb: np.ndarray, pose: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """``base_link`` points -> ``map`` for the robot pose (x, y, yaw)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * xb - s * yb, pose[1] + s * xb + c * yb


def paper_to_world(
    x0: np.ndarray, y0: np.ndarray, alpha: float, pose: tuple[float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 6-7 in REP-103: paper floor point -> ``map`` for the robot pose (x, y, yaw)."""
    return base_to_world(*paper_to_base(x0, y0, alpha), pose)


def floor_from_pinhole(
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    centre: tuple[float, float],
    height: float,
    pitch: float,
    mount_x: float,
    mount_y: float,
    yaw: float,
) -> FloorParams:
    """Eq. 4-7's parameters of a pinhole camera at ``height`` m, pitched down ``pitch`` rad.

    The derivation of :func:`occfuse.sim.camera.pattern.calibration_truth` (no roll; v axis down):
    ``Δu = cx - uc``, ``Δv = cy - vc - fy tanθ``, ``X = -h fy / (fx cosθ)``, ``Y = -h fy / cos²θ``,
    ``xcam = -my cosα + mx sinα``, ``ycam = mx cosα + my sinα - h tanθ``.
    """
    uc, vc = centre
    ct, tt = math.cos(pitch), math.tan(pitch)
    ca, sa = math.cos(yaw), math.sin(yaw)
    return FloorParams(
        cx - uc,
        cy - vc - fy * tt,
        -height * fy / (fx * ct),
        -height * fy / ct**2,
        -mount_y * ca + mount_x * sa,
        mount_x * ca + mount_y * sa - height * tt,
        yaw,
    )


def camera_foot(fp: FloorParams) -> tuple[float, float]:
    """The floor point below the camera in ``base_link``: the origin of the viewing beams.

    Assumes square pixels and the principal row at the distortion centre (``fx = fy``,
    ``cy = vc``), under which ``sinθ = -Δv X / Y``, ``f = Y cosθ / X`` and
    ``h = -Y cos²θ / f``; the foot is ``(xcam, ycam + h tanθ)`` in the paper frame. Falls back to
    ``(xcam, ycam)`` when the parameters do not fit that assumption.
    """
    s = -fp.delta_v * fp.X / fp.Y if fp.Y else 2.0
    if not 0.0 < abs(s) < 1.0:
        return paper_to_base(np.array(fp.xcam), np.array(fp.ycam), fp.alpha)  # type: ignore
    c = math.sqrt(1.0 - s * s)
    f = fp.Y * c / fp.X
    h = abs(fp.Y * c * c / f)
    xb, yb = paper_to_base(np.array(fp.xcam), np.array(fp.ycam + h * abs(s) / c), fp.alpha)
    return float(xb), float(yb)


@dataclass(frozen=True)
class CameraGeometry:
    """Everything that maps a camera's pixels to the floor: image size, distortion, eq. 4-7."""

    width: int
    height: int
    distortion: Distortion
    floor: FloorParams

    def pixel_to_base(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Observed pixels (n, 2) -> floor points (n, 2) in ``base_link`` (NaN off the floor)."""
        up, vp = self.distortion.corrected(uv).T
        x0, y0, valid = image_to_paper(up, vp, self.floor)
        xb, yb = paper_to_base(x0, y0, self.floor.alpha)
        return np.column_stack([xb, yb]), valid

    def base_to_pixel(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Floor points (n, 2) in ``base_link`` -> observed pixels (n, 2) and 'in the image'."""
        xy = np.asarray(xy, float).reshape(-1, 2)
        x0, y0 = base_to_paper(xy[:, 0], xy[:, 1], self.floor.alpha)
        up, vp, valid = paper_to_image(x0, y0, self.floor)
        ideal = np.column_stack([up, vp]) + self.distortion.centre
        obs = np.full_like(ideal, np.nan)
        r_max = 1.5 * math.hypot(self.width, self.height)
        if valid.any():
            obs[valid] = self.distortion.distort(ideal[valid], r_max)
        with np.errstate(invalid="ignore"):
            inside = valid & (obs[:, 0] >= -0.5) & (obs[:, 0] <= self.width - 0.5)
            inside &= (obs[:, 1] >= -0.5) & (obs[:, 1] <= self.height - 0.5)
        return obs, inside

    def horizon_row(self) -> float:
        """The observed row of the horizon at the image's centre column (may lie off the image)."""
        centre = self.distortion.centre
        ideal = np.array([[centre[0] + self.floor.delta_u, centre[1] + self.floor.delta_v]])
        return float(self.distortion.distort(ideal, 4 * math.hypot(self.width, self.height))[0, 1])


# ---- the pixel -> cell look-up, built once ----------------------------------------------------


@dataclass(frozen=True, eq=False)
class FloorLookup:
    """The precomputed map from an image's pixels to a robot-fixed bird's-eye grid, and beams.

    Attributes
    ----------
    origin
        (x, y) m in ``base_link`` of the lower-left corner of local cell (0, 0); rows along +y.
    resolution
        Cell side, m.
    shape
        (rows, cols) of the local grid.
    row0
        The first image row used; rows above it (the horizon, or floor beyond ``max_range``) are
        never read.
    matrix
        CSR (n_cells, (height - row0) * width): each in-view cell's row averages the pixels whose
        floor point falls in it, or holds the one pixel its centre projects to when none does.
    in_view
        (rows, cols) bool: cells with a non-empty row in ``matrix``.
    foot
        (x, y) m in ``base_link``: where the beams start (:func:`camera_foot`).
    beam_angles
        (n_beams,) rad in ``base_link``.
    beam_cells
        (n_beams, n_steps) int32 flat local-cell index of each step, -1 out of view (the debug
        views draw the beams on the bird's-eye grid with it).
    beam_dist
        (n_steps,) m from ``foot`` of each step.
    beam_matrix
        CSR (n_beams * n_steps, (height - row0) * width): each step's row averages the pixels
        whose floor point lies in its bin, the beam's angular step wide and a cell deep along it
        (or holds the one pixel the bin's centre projects to when none does). The beams read
        these bins, not the bird's-eye cells: a square cell that a face crosses obliquely holds
        floor beside the beam, so a beam sampling it found the border up to 0.9 cell before a
        face at 45 degrees; a bin is crossed along the beam only.
    beam_valid
        (n_beams, n_steps) bool: steps read (a non-empty bin within the beam's first in-view run).
    """

    origin: tuple[float, float]
    resolution: float
    shape: tuple[int, int]
    row0: int
    width: int
    matrix: sparse.csr_matrix
    in_view: np.ndarray
    foot: tuple[float, float]
    beam_angles: np.ndarray
    beam_cells: np.ndarray
    beam_dist: np.ndarray
    beam_matrix: sparse.csr_matrix
    beam_valid: np.ndarray

    def to_cells(self, pixels: np.ndarray) -> np.ndarray:
        """Per-pixel values (height - row0, width[, k]) -> per-cell values (rows, cols[, k])."""
        flat = pixels.reshape(self.matrix.shape[1], -1)
        out = self.matrix @ flat
        return out.reshape(*self.shape, *pixels.shape[2:]).astype(np.float32)


def build_floor_lookup(
    geom: CameraGeometry,
    resolution: float = 0.05,
    max_range: float = 5.0,
    beam_step_rad: float | None = None,
) -> FloorLookup:
    """Build the :class:`FloorLookup` of a camera once (eq. 1-5 for every pixel).

    Pixels at or above the horizon, and those whose floor point lies farther than ``max_range``
    from the camera's foot, are masked. Beams fan out from the foot over the view, one every
    ``beam_step_rad`` (default: one cell at ``max_range``), sampled every cell.
    """
    w, h = geom.width, geom.height
    uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
    xy, valid = geom.pixel_to_base(np.column_stack([uu.ravel(), vv.ravel()]))
    foot = camera_foot(geom.floor)
    dist = np.hypot(xy[:, 0] - foot[0], xy[:, 1] - foot[1])
    valid &= np.isfinite(dist) & (dist <= max_range)
    if not valid.any():
        raise ValueError("no pixel of the image sees the floor within max_range")
    rows_used = np.flatnonzero(valid.reshape(h, w).any(axis=1))
    row0 = int(rows_used[0])
    valid = valid.reshape(h, w)[row0:].ravel()
    xy = xy.reshape(h, w, 2)[row0:].reshape(-1, 2)
    res = float(resolution)
    lo = np.floor(xy[valid].min(0) / res) * res
    hi = np.ceil(xy[valid].max(0) / res) * res
    shape = (round((hi[1] - lo[1]) / res) + 1, round((hi[0] - lo[0]) / res) + 1)
    n_pix = valid.size
    cell = np.full(n_pix, -1, np.int64)
    ci = np.floor((xy[valid] - lo) / res).astype(np.int64)
    cell[valid] = ci[:, 1] * shape[1] + ci[:, 0]
    n_cells = shape[0] * shape[1]
    pix = np.flatnonzero(valid)

    def cell_centres(ids: np.ndarray) -> np.ndarray:
        rr, cc = np.divmod(ids, shape[1])
        return np.column_stack([lo[0] + (cc + 0.5) * res, lo[1] + (rr + 0.5) * res])

    matrix = _averaging(
        geom, cell[pix], pix, n_cells, np.ones(n_cells, bool), cell_centres, valid, row0, foot,
        max_range,
    )  # fmt: skip
    in_view = (np.diff(matrix.indptr) > 0).reshape(shape)
    angles, cells, steps = _beams(
        in_view, (float(lo[0]), float(lo[1])), res, foot, max_range, beam_step_rad
    )
    beam_matrix, beam_valid = _beam_bins(
        geom, xy, valid, pix, foot, angles, steps, res, row0, cells >= 0
    )
    return FloorLookup(
        (float(lo[0]), float(lo[1])),
        res,
        shape,
        row0,
        w,
        matrix,
        in_view,
        foot,
        angles,
        cells,
        steps,
        beam_matrix,
        beam_valid,
    )


def _beam_bins(
    geom: CameraGeometry,
    xy: np.ndarray,
    valid: np.ndarray,
    pix: np.ndarray,
    foot: tuple[float, float],
    angles: np.ndarray,
    dist: np.ndarray,
    res: float,
    row0: int,
    in_beam: np.ndarray,
) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Each beam step's own pixels: those whose floor point lies in the step's sector (the
    beam's angular step wide) and range bin (a cell deep); a bin with none holds the pixel its
    centre projects to. Returns the CSR (n_beams * n_steps, n_pix) averaging matrix and the
    (n_beams, n_steps) mask of bins read (within each beam's first in-view run)."""
    n_beams, n_steps = len(angles), len(dist)
    step = float(angles[1] - angles[0]) if n_beams > 1 else 1.0
    p = xy[valid]
    ang = np.arctan2(p[:, 1] - foot[1], p[:, 0] - foot[0])
    d = np.hypot(p[:, 0] - foot[0], p[:, 1] - foot[1])
    bi = np.floor((ang - angles[0]) / step + 0.5).astype(np.int64)
    ki = np.floor(d / res).astype(np.int64)
    ok = (bi >= 0) & (bi < n_beams) & (ki >= 0) & (ki < n_steps)
    bins = bi[ok] * n_steps + ki[ok]
    cols = pix[ok]

    def bin_centres(ids: np.ndarray) -> np.ndarray:
        eb, ek = np.divmod(ids, n_steps)
        return np.column_stack(
            [foot[0] + dist[ek] * np.cos(angles[eb]), foot[1] + dist[ek] * np.sin(angles[eb])]
        )

    matrix = _averaging(
        geom, bins, cols, n_beams * n_steps, in_beam.ravel(), bin_centres, valid, row0, foot,
        math.inf,  # (the bins' centres lie within max_range: the steps stop before it)
    )  # fmt: skip
    has = (np.diff(matrix.indptr) > 0).reshape(n_beams, n_steps) & in_beam
    return matrix, has


def _averaging(
    geom: CameraGeometry,
    group: np.ndarray,
    pix: np.ndarray,
    n_groups: int,
    wanted: np.ndarray,
    centre_of: Callable[[np.ndarray], np.ndarray],
    valid: np.ndarray,
    row0: int,
    foot: tuple[float, float],
    max_range: float,
) -> sparse.csr_matrix:
    """CSR (n_groups, n_pix) whose row ``g`` averages the pixels ``pix[group == g]``; a wanted
    group with none holds the one pixel its centre (``centre_of(ids)``, m in ``base_link``)
    projects to, if that sees the floor within ``max_range`` of the foot (nearest pixel)."""
    from scipy import sparse  # here: a laser or sonar build never loads scipy (~20 MB)

    counts = np.bincount(group, minlength=n_groups)
    empty = np.flatnonzero((counts == 0) & wanted)
    centres = centre_of(empty).reshape(-1, 2)
    obs, inside = geom.base_to_pixel(centres)
    inside &= np.hypot(centres[:, 0] - foot[0], centres[:, 1] - foot[1]) <= max_range
    w = geom.width
    pu = np.clip(np.round(obs[inside, 0]), 0, w - 1).astype(np.int64)
    pv = np.round(obs[inside, 1]).astype(np.int64) - row0
    ok = pv >= 0
    fill_pix = pv[ok] * w + pu[ok]
    seen = valid[fill_pix]
    fill = empty[inside][ok][seen]
    data = np.concatenate([1.0 / counts[group], np.ones(len(fill))]).astype(np.float32)
    rows = np.concatenate([group, fill])
    cols = np.concatenate([pix, fill_pix[seen]])
    return sparse.csr_matrix((data, (rows, cols)), shape=(n_groups, valid.size))


def _beams(
    in_view: np.ndarray,
    origin: tuple[float, float],
    res: float,
    foot: tuple[float, float],
    max_range: float,
    step: float | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Beams from the foot over the view: angles, local cells per step (-1 outside), distances."""
    rows, cols = in_view.shape
    rr, cc = np.nonzero(in_view)
    ang = np.arctan2(origin[1] + (rr + 0.5) * res - foot[1], origin[0] + (cc + 0.5) * res - foot[0])
    step = step or res / max_range
    a0, a1 = float(ang.min()), float(ang.max())
    angles = np.arange(a0 + 0.5 * step, a1, step) if a1 - a0 > step else np.array([0.5 * (a0 + a1)])
    dist = np.arange(0.5 * res, max_range, res)
    x = foot[0] + dist[None, :] * np.cos(angles)[:, None]
    y = foot[1] + dist[None, :] * np.sin(angles)[:, None]
    c = np.floor((x - origin[0]) / res).astype(np.int64)
    r = np.floor((y - origin[1]) / res).astype(np.int64)
    inside = (r >= 0) & (r < rows) & (c >= 0) & (c < cols)
    flat = np.where(inside, r * cols + c, 0)
    seen = inside & in_view.ravel()[flat]
    # a beam is its first in-view run: nothing after it leaves the view
    started = np.cumsum(seen, axis=1) > 0
    ended = np.cumsum(started & ~seen, axis=1) > 0
    keep = seen & ~ended
    return angles, np.where(keep, flat, -1).astype(np.int32), dist


def mount_from_optical(quaternion: tuple[float, float, float, float]) -> tuple[float, float]:
    """Pitch (down, rad) and yaw (rad) of a camera optical frame (z forward, y down) on the robot.

    ``quaternion`` (x, y, z, w) is the optical frame's rotation in ``base_link`` (as in
    ``/tf_static``); its z axis is ``(cosθ cosψ, cosθ sinψ, -sinθ)``.
    """
    qx, qy, qz, qw = quaternion
    zx = 2 * (qx * qz + qw * qy)
    zy = 2 * (qy * qz - qw * qx)
    zz = 1 - 2 * (qx * qx + qy * qy)
    return math.asin(max(-1.0, min(1.0, -zz))), math.atan2(zy, zx)
