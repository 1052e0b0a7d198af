"""The camera's three calibrations, pure: arrays in, parameters out.

- Distortion (eq. 1-3, Fig. 2): points detected on the pattern's straight lines, then least
  squares on their distances to lines fitted through the corrected points. Traps guarded:
  ``d`` is normalised by the squared half-diagonal ``R²`` (the coefficients are fitted as
  ``k_i = p_i R^{2i}``, all of order 1); the residual is scale-free (the corrected points are
  rescaled to the observed points' RMS radius, so shrinking the image cannot lower it); and the
  correction must stay monotone to the image corners (a penalty during the fit, a check after).
- Ground (eq. 4-7): the reference box's floor contact in the image (the lowest box pixel of
  each column) mapped to the floor must lie on the box faces the laser sees, and the box's two
  silhouette corners must meet the laser's extreme points; least squares over
  ``Δu, Δv, X, Y, xcam, ycam, α``, started from a floor homography (``cv2.findHomography``),
  which also serves as the roll cross-check (a roll-free camera has ``h31 = 0``).
- Profile (eq. 13): pixel labels from a range scan or a pattern grid, added into histograms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from scipy import ndimage, optimize

from occfuse.core.grid import GridSpec
from occfuse.core.sensors.camera.geometry import (
    CameraGeometry,
    Distortion,
    FloorParams,
    PaperDistortion,
    base_to_world,
    camera_foot,
    image_to_paper,
    monotone_radius,
    paper_to_base,
)
from occfuse.core.sensors.camera.profiles import HistogramProfile, accumulate, merge

# ---- distortion -----------------------------------------------------------------------------


def _line_points(
    dark: np.ndarray, along: np.ndarray, across: np.ndarray, min_len: int
) -> list[np.ndarray]:
    """Sub-pixel centres (k, 2) as (row, centre col) of the vertical lines of ``dark``."""
    mask = along > 96
    labels, _n = ndimage.label(mask, structure=np.ones((3, 3)))
    block = cv2.dilate((across > 64).astype(np.uint8), np.ones((3, 7), np.uint8)) > 0
    out = []
    cols = np.arange(dark.shape[1], dtype=float)
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None or sl[0].stop - sl[0].start < min_len:
            continue
        pts = []
        for r in range(sl[0].start, sl[0].stop):
            c = np.flatnonzero(labels[r, sl[1]] == k) + sl[1].start
            if c.size == 0 or c.size > 8 or block[r, c].any():
                continue
            lo, hi = max(c.min() - 2, 0), min(c.max() + 3, dark.shape[1])
            w = dark[r, lo:hi]
            if w.sum() <= 0:
                continue
            pts.append((r, float((w * cols[lo:hi]).sum() / w.sum())))
        if len(pts) >= min_len // 2:
            out.append(np.array(pts, float))
    return out


def detect_pattern_lines(gray: np.ndarray, min_len: int = 30) -> list[np.ndarray]:
    """Points on the straight lines of a Fig. 2 pattern image (dark lines on white).

    Vertical and horizontal lines are separated by grey openings with 1×11 and 11×1 kernels;
    each connected line gives, per row (column), the darkness-weighted centre of the line's
    pixels, skipping rows within reach of a crossing line. Returns a list of (k, 2) arrays of
    observed pixels (u, v).
    """
    dark = 255.0 - np.asarray(gray, np.float32)
    vert = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((11, 1), np.uint8))
    horz = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((1, 11), np.uint8))
    lines = [p[:, ::-1] for p in _line_points(dark, vert, horz, min_len)]  # (col, row)
    lines += list(_line_points(dark.T, horz.T, vert.T, min_len))  # transposed: (row->u, col->v)
    return [ln for ln in lines if len(ln) >= 10]


def _line_residuals(pts: list[np.ndarray]) -> np.ndarray:
    """Distances of each line's points to its total-least-squares line."""
    out = []
    for p in pts:
        q = p - p.mean(0)
        cov = q.T @ q
        _, vecs = np.linalg.eigh(cov)
        out.append(q @ vecs[:, 0])
    return np.concatenate(out)


@dataclass(frozen=True)
class DistortionFit:
    """Result of :func:`fit_distortion`: eq. 1-3's parameters and straightness residuals (px)."""

    distortion: PaperDistortion
    rms_before: float
    rms_after: float
    monotone: bool
    lines: int
    points: int

    def report(self) -> dict[str, Any]:
        """Plain data for camera.yaml and the CLI."""
        return {
            "rms_before_px": self.rms_before,
            "rms_after_px": self.rms_after,
            "monotone_to_corners": self.monotone,
            "lines": self.lines,
            "points": self.points,
        }


def _corrected(lines: list[np.ndarray], q: np.ndarray, r2: float) -> list[np.ndarray]:
    """Corrected points (eq. 1-3 with normalised d) rescaled to the observed RMS radius."""
    c = q[:2]
    rel = [p - c for p in lines]
    allr = np.concatenate(rel)
    out = []
    for p in rel:
        dn = np.sum(p * p, 1, keepdims=True) / r2
        out.append(p * (1 + dn * (q[2] + dn * (q[3] + dn * q[4]))))
    allc = np.concatenate(out)
    scale = math.sqrt(np.mean(np.sum(allr**2, 1)) / max(np.mean(np.sum(allc**2, 1)), 1e-12))
    return [p * scale for p in out]


def fit_distortion(
    lines: list[np.ndarray], width: int, height: int, fit_centre: bool = True
) -> DistortionFit:
    """Fit eq. 1-3's ``uc, vc, p1, p2, p3`` to points (k, 2) on straight lines.

    Raises
    ------
    ValueError
        The fitted correction is not monotone out to the image corners.
    """
    r2 = (width / 2.0) ** 2 + (height / 2.0) ** 2
    corner = math.sqrt(r2) * 1.05
    radii = np.linspace(0.0, 1.05, 50) ** 2  # normalised d up to beyond the corners
    x0 = np.array([(width - 1) / 2.0, (height - 1) / 2.0, 0.0, 0.0, 0.0])

    def resid(q: np.ndarray) -> np.ndarray:
        qq = q if fit_centre else np.r_[x0[:2], q]
        d = _line_residuals(_corrected(lines, qq, r2))
        gp = 1 + radii * (3 * qq[2] + radii * (5 * qq[3] + radii * 7 * qq[4]))
        return np.concatenate([d, 100.0 * np.maximum(0.05 - gp, 0.0)])

    start = x0 if fit_centre else x0[2:]
    sol = optimize.least_squares(
        resid,
        start,
        x_scale=np.r_[[10.0, 10.0] if fit_centre else [], [0.1, 0.1, 0.1]],
        method="trf",
    )
    q = sol.x if fit_centre else np.r_[x0[:2], sol.x]
    n = sum(len(p) for p in lines)
    before = float(np.sqrt(np.mean(_line_residuals(_corrected(lines, x0, r2)) ** 2)))
    after = float(np.sqrt(np.mean(_line_residuals(_corrected(lines, q, r2)) ** 2)))
    dist = PaperDistortion(
        float(q[0]), float(q[1]), float(q[2] / r2), float(q[3] / r2**2), float(q[4] / r2**3)
    )
    monotone = monotone_radius(dist, corner) >= corner
    if not monotone:
        raise ValueError("the fitted distortion folds over inside the image")
    return DistortionFit(dist, before, after, monotone, len(lines), n)


def straightness_rms(lines: list[np.ndarray], dist: PaperDistortion) -> float:
    """RMS distance (px) of eq. 1-3-corrected line points to their fitted lines."""
    return float(np.sqrt(np.mean(_line_residuals([dist.corrected(p) for p in lines]) ** 2)))


# ---- ground ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BoxObservation:
    """One image of the reference box: its floor contact and the laser's view of it.

    ``bottom`` (k, 2) corrected pixels ``(u', v')`` of the box's floor contact, left to right;
    ``laser`` (m, 2) the laser's points on the box in ``base_link``, by angle.
    """

    bottom: np.ndarray
    laser: np.ndarray


def red_mask(bgr: np.ndarray) -> np.ndarray:
    """Pixels of the (saturated red) reference box, bool (rows, cols)."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    m = ((hsv[..., 0] < 8) | (hsv[..., 0] > 172)) & (hsv[..., 1] > 110) & (hsv[..., 2] > 60)
    return m


def box_observation(
    bgr: np.ndarray,
    distortion: Distortion,
    angles: np.ndarray,
    ranges: np.ndarray,
    background: np.ndarray,
    laser_mount: tuple[float, float, float],
    min_area: int = 80,
    trim: int = 3,
) -> BoxObservation | None:
    """The box's floor contact in one image and its laser points (None when not usable).

    ``background`` (n,) is each beam's range without the box (e.g. the most frequent over the
    log); beams 0.1 m shorter hit the box.
    """
    mask = red_mask(bgr)
    labels, n = ndimage.label(mask)
    if n == 0:
        return None
    sizes = ndimage.sum(mask, labels, range(1, n + 1))
    k = int(np.argmax(sizes)) + 1
    if sizes[k - 1] < min_area:
        return None
    blob = labels == k
    h, w = blob.shape
    rows, cols = np.nonzero(blob)
    if rows.max() >= h - 1 or cols.min() <= 0 or cols.max() >= w - 1:
        return None  # cut by the image border: the contact is not all seen
    us = np.arange(cols.min() + trim, cols.max() - trim + 1)
    if us.size < 5:
        return None
    bottom_v = np.array([np.flatnonzero(blob[:, u]).max() for u in us], float) + 0.5
    # the contact line is the flat part of the bottom contour: at the silhouette's ends the
    # lowest box pixel climbs a vertical edge (they lean inwards in a pitched camera)
    slope = np.abs(np.gradient(bottom_v))
    flat = ndimage.median_filter((slope < 1.5).astype(np.uint8), size=3, mode="nearest") > 0
    if flat.sum() < 5:
        return None
    first, last = np.flatnonzero(flat)[[0, -1]]
    keep = np.zeros_like(flat)
    keep[first : last + 1] = True
    smooth = ndimage.median_filter(bottom_v, size=5, mode="nearest")
    keep &= np.abs(bottom_v - smooth) <= 1.5
    obs = np.column_stack([us[keep].astype(float), bottom_v[keep]])
    r = np.asarray(ranges, float)
    hit = np.isfinite(r) & (r < background - 0.1)
    if hit.sum() < 3:
        return None
    idx = np.flatnonzero(hit)
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    best = max(groups, key=len)
    a = np.asarray(angles, float)[best] + laser_mount[2]
    pts = np.column_stack(
        [laser_mount[0] + r[best] * np.cos(a), laser_mount[1] + r[best] * np.sin(a)]
    )
    return BoxObservation(distortion.corrected(obs), pts)


def group_observations(obs: list[BoxObservation], tol: float = 0.05) -> list[BoxObservation]:
    """Merge consecutive observations of the same box position (laser centroid within ``tol``)."""
    out: list[list[BoxObservation]] = []
    for o in obs:
        if out and np.linalg.norm(out[-1][0].laser.mean(0) - o.laser.mean(0)) < tol:
            out[-1].append(o)
        else:
            out.append([o])
    merged = []
    for g in out:
        mid = g[len(g) // 2]
        merged.append(BoxObservation(np.concatenate([x.bottom for x in g]), mid.laser))
    return merged


def _seg_dist(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance of points (k, 2) to a polyline (m, 2)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(
        np.einsum("kmi,mi->km", p[:, None] - a[None], ab) / np.maximum(np.sum(ab * ab, 1), 1e-12),
        0,
        1,
    )
    near = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(p[:, None] - near, axis=2).min(1)


def _to_base(uv: np.ndarray, fp: FloorParams) -> np.ndarray:
    x0, y0, _ = image_to_paper(uv[:, 0], uv[:, 1], fp)
    return np.column_stack(paper_to_base(x0, y0, fp.alpha))


def _ends(o: BoxObservation) -> tuple[np.ndarray, np.ndarray]:
    """(2, 2) image ends (left, right) and the matching laser extremes (by bearing)."""
    img = o.bottom[[np.argmin(o.bottom[:, 0]), np.argmax(o.bottom[:, 0])]]
    bearing = np.arctan2(o.laser[:, 1], o.laser[:, 0])
    las = o.laser[[np.argmax(bearing), np.argmin(bearing)]]  # image left = larger bearing
    return img, las


@dataclass(frozen=True)
class GroundFit:
    """Result of :func:`fit_ground`: eq. 4-7's parameters, residuals (m) and the homography."""

    floor: FloorParams
    rms_m: float
    max_m: float
    homography: tuple[float, ...]
    homography_rms_m: float
    roll_deg: float
    boxes: int
    extra: dict[str, Any] = field(default_factory=dict)

    def report(self) -> dict[str, Any]:
        """Plain data for camera.yaml and the CLI."""
        return {
            "rms_m": self.rms_m,
            "max_m": self.max_m,
            "boxes": self.boxes,
            "homography": list(self.homography),
            "homography_rms_m": self.homography_rms_m,
            "roll_deg_from_homography": self.roll_deg,
        }


def _floor_from_h(h: np.ndarray) -> FloorParams:
    """Eq. 4-5's parameters (α = 0) from a pixel -> base_link floor homography."""
    hp = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ h  # -> paper frame
    hp = hp / hp[2, 1]
    dv = -hp[2, 2]
    X, xcam, ycam = -hp[0, 0], hp[0, 1], hp[1, 1]
    du = (hp[0, 2] + xcam * dv) / X if X else 0.0
    Y = -hp[1, 2] - ycam * dv
    return FloorParams(float(du), float(dv), float(X), float(Y), float(xcam), float(ycam), 0.0)


def fit_ground(obs: list[BoxObservation], ends_weight: float = 0.5) -> GroundFit:
    """Fit eq. 4-7's seven parameters to box observations (see the module docstring)."""
    img_ends = np.concatenate([_ends(o)[0] for o in obs])
    las_ends = np.concatenate([_ends(o)[1] for o in obs])
    hom, _ = cv2.findHomography(img_ends, las_ends, cv2.RANSAC, 0.05)
    if hom is None:
        raise ValueError("no floor homography fits the reference-box ends")
    init = _floor_from_h(hom)

    def resid(q: np.ndarray) -> np.ndarray:
        fp = FloorParams(*q)
        parts = []
        for o in obs:
            p = _to_base(o.bottom, fp)
            d = _seg_dist(np.nan_to_num(p, nan=1e3), o.laser)
            parts.append(d / math.sqrt(len(d)))
            ie, le = _ends(o)
            parts.append(ends_weight * (np.nan_to_num(_to_base(ie, fp), nan=1e3) - le).ravel())
        return np.concatenate(parts)

    q0 = np.array([init.delta_u, init.delta_v, init.X, init.Y, init.xcam, init.ycam, 0.0])
    scale = np.abs(q0) * 0.1 + np.array([1.0, 1.0, 0.01, 1.0, 0.01, 0.01, 0.01])
    sol = optimize.least_squares(resid, q0, x_scale=scale, loss="soft_l1", f_scale=0.02)
    fp = FloorParams(*(float(v) for v in sol.x))
    d_all = np.concatenate([_seg_dist(_to_base(o.bottom, fp), o.laser) for o in obs])
    # the homography cross-check on every contact point matched to its nearest laser face point
    src, dst = [], []
    for o in obs:
        p = _to_base(o.bottom, fp)
        j = np.argmin(np.linalg.norm(p[:, None] - o.laser[None], axis=2), axis=1)
        src.append(o.bottom)
        dst.append(o.laser[j])
    src_a, dst_a = np.concatenate([img_ends, *src]), np.concatenate([las_ends, *dst])
    h2, _ = cv2.findHomography(src_a, dst_a, cv2.RANSAC, 0.03)
    h2 = hom if h2 is None else h2
    proj = cv2.perspectiveTransform(img_ends.reshape(-1, 1, 2), h2).reshape(-1, 2)
    h_rms = float(np.sqrt(np.mean(np.sum((proj - las_ends) ** 2, 1))))
    hp = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ h2
    rot = math.atan2(hp[2, 0], hp[2, 1])
    return GroundFit(
        fp,
        float(np.sqrt(np.mean(d_all**2))),
        float(d_all.max()),
        tuple(float(v) for v in (h2 / h2[2, 2]).ravel()),
        h_rms,
        math.degrees(rot),
        len(obs),
    )


def floor_error(
    fit: FloorParams, truth: FloorParams, geom_truth: CameraGeometry, max_range: float = 4.0
) -> np.ndarray:
    """Distances (m) between the floor points of every 4th pixel under ``fit`` and ``truth``
    (the same distortion), for pixels whose true floor point is within ``max_range`` of the foot.
    """
    w, h = geom_truth.width, geom_truth.height
    uu, vv = np.meshgrid(np.arange(0, w, 4, dtype=float), np.arange(0, h, 4, dtype=float))
    uv = geom_truth.distortion.corrected(np.column_stack([uu.ravel(), vv.ravel()]))
    a, b = _to_base(uv, truth), _to_base(uv, fit)
    foot = camera_foot(truth)
    near = np.hypot(a[:, 0] - foot[0], a[:, 1] - foot[1]) <= max_range
    return np.linalg.norm(a[near] - b[near], axis=1)


# ---- profile labels -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PixelTable:
    """Floor points in ``base_link`` of the image rows from ``row0`` (NaN off the floor)."""

    xy: np.ndarray  # (n_pixels, 2)
    row0: int

    @classmethod
    def build(cls, geom: CameraGeometry, max_range: float = 5.0) -> PixelTable:
        """Eq. 1-5 for every pixel; rows wholly beyond ``max_range`` dropped."""
        w, h = geom.width, geom.height
        uu, vv = np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float))
        xy, valid = geom.pixel_to_base(np.column_stack([uu.ravel(), vv.ravel()]))
        foot = camera_foot(geom.floor)
        far = ~valid | (np.hypot(xy[:, 0] - foot[0], xy[:, 1] - foot[1]) > max_range)
        xy[far] = np.nan
        ok_rows = np.flatnonzero(~far.reshape(h, w).all(1))
        row0 = int(ok_rows[0]) if ok_rows.size else h
        return cls(xy.reshape(h, w, 2)[row0:].reshape(-1, 2), row0)

    def labels_from_ranges(
        self, origin: tuple[float, float], bearing: np.ndarray, first: np.ndarray, margin: float
    ) -> np.ndarray:
        """Labels from the first obstacle distance ``first`` (n,) at sorted bearings (n,)."""
        d = np.hypot(self.xy[:, 0] - origin[0], self.xy[:, 1] - origin[1])
        a = np.arctan2(self.xy[:, 1] - origin[1], self.xy[:, 0] - origin[0])
        ok = np.isfinite(d)
        j = np.clip(np.searchsorted(bearing, np.where(ok, a, 0.0)), 0, len(bearing) - 1)
        j2 = np.clip(j - 1, 0, len(bearing) - 1)
        pick = np.where(np.abs(bearing[j] - a) < np.abs(bearing[j2] - a), j, j2)
        r = first[pick]
        lab = np.full(d.shape, -1, np.int8)
        lab[ok & (d < r - margin)] = 0
        lab[ok & np.isfinite(r) & (d > r + margin)] = 1
        return lab

    def labels_from_scan(
        self,
        angles: np.ndarray,
        ranges: np.ndarray,
        range_max: float,
        laser_mount: tuple[float, float, float],
        margin: float = 0.1,
    ) -> np.ndarray:
        """Pixel labels (n,) int8 from a laser scan: 0 free (floor before the first hit),
        1 occupied (behind it), -1 unknown (near the hit, or beyond a max-range reading)."""
        r = np.asarray(ranges, float)
        first = np.where(np.isfinite(r) & (r < range_max), r, np.inf)
        bearing = np.asarray(angles, float) + laser_mount[2]
        order = np.argsort(bearing)
        lab = self.labels_from_ranges(laser_mount[:2], bearing[order], first[order], margin)
        return lab

    def labels_from_pattern(
        self,
        occupancy: np.ndarray,
        spec: GridSpec,
        pose: tuple[float, float, float],
        margin: float = 0.1,
        n_beams: int = 361,
        max_range: float = 8.0,
    ) -> np.ndarray:
        """Pixel labels from a pattern grid by ray casting from the robot at ``pose``."""
        bearing = np.linspace(-math.pi, math.pi, n_beams)
        steps = np.arange(0.0, max_range, spec.resolution_m * 0.5)
        xw, yw = base_to_world(
            np.cos(bearing)[:, None] * steps, np.sin(bearing)[:, None] * steps, pose
        )
        rr, cc = spec.world_to_cell(xw, yw)
        inside = spec.contains(rr, cc)
        occ = np.zeros(rr.shape, bool)
        occ[inside] = occupancy[rr[inside], cc[inside]] > 0.5
        first = np.where(occ.any(1), steps[occ.argmax(1)], np.inf)
        return self.labels_from_ranges((0.0, 0.0), bearing, first, margin)


def add_to_histogram(
    hist: HistogramProfile, hsv8: np.ndarray, labels: np.ndarray
) -> HistogramProfile:
    """Eq. 13's counts plus one image's labelled pixels (8-bit HSV_FULL (n, 3), labels (n,))."""
    return merge(hist, accumulate(hsv8, labels, hist.f.shape[0]))
