"""The simulator's camera: a monocular colour camera on the robot, looking at a flat floor.

Conventions
-----------
- World frame ``map``, REP-103 (x forward, y left, z up); a robot pose is ``(x, y, yaw)``
  (a :class:`~occfuse.types.Pose2D` or any 3-sequence). The camera sits on ``base_link`` at
  ``spec.mount`` (x, y; ``z`` is its height h above the floor; ``yaw`` is the camera yaw α
  relative to the robot), pitched down by θ = ``spec.pitch_deg``, with no roll.
- Camera optical frame: z along the viewing direction, x right, y down (as ``/tf_static``).
  Ideal pinhole pixel: ``u_i = fx Xc/Zc + cx``, ``v_i = fy Yc/Zc + cy``; ``cx, cy`` default to
  ``((width-1)/2, (height-1)/2)``. Pixel ``(u, v)`` = (column, row) is the pixel's *centre*, the
  OpenCV convention; the image covers ``[-0.5, width-0.5] x [-0.5, height-0.5]``.
- Distortion: the paper's eq. 1-3 in the *undistorting* direction. An observed pixel (u, v) has
  ``d = (u-uc)^2 + (v-vc)^2`` and corrected coordinates ``u' = (u-uc)(1 + p1 d + p2 d^2 + p3 d^3)``
  (same for v'); it shows the ideal pixel ``(uc + u', vc + v')``. ``uc, vc`` default to the image
  centre. Radially, an observed radius r shows the ideal radius ``g(r) = r(1 + p1 r^2 + ...)``;
  ``p1 > 0`` is *barrel* distortion (g(r) > r: the image is compressed towards its edges), and
  ``p1 < 0`` pincushion. :class:`CameraModel` requires g to be monotone on the image.

Rendering draws the ideal pinhole image on a canvas large enough for the ideal coordinates of
every output pixel, then resamples it once with ``cv2.remap`` through maps computed from eq. 1-3
in the constructor. Projection inverts eq. 1-3 radially by safeguarded Newton iteration.
:func:`calibration_truth` derives the paper's floor parameters (eq. 4-7) from this geometry.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any, Union

import cv2
import numpy as np

from occfuse.sim.world import CameraSpec, Faces, Floor
from occfuse.types import CameraInfo, Pose2D

RobotPose = Union[Pose2D, Sequence[float], np.ndarray]  # noqa: UP007 (a runtime alias)

NEAR_M = 0.05  #: near clipping plane, m in front of the camera (Zc)
PIECE_M = 0.5  #: faces are split into pieces at most this long before depth sorting
SHIFT = 4  #: fractional bits of the polygon vertices given to cv2.fillPoly
SUPER = 4  #: sub-pixels per pixel along each axis of the layer the faces are drawn into (2^k)
CEILING_BGR = (236.0, 234.0, 230.0)  #: colour above the horizon and above wall tops
SENSOR_NOISE_STD = 2.0  #: std of the per-pixel sensor noise, 0-255 units
FACE_JITTER = 0.04  #: relative std of the fixed per-face brightness variation
SHADOW_M, SHADOW_DEPTH = 0.15, 0.35  #: reach (m) and depth (fraction) of the floor shadows
_NOISE_128 = np.array(
    [128 + round(SENSOR_NOISE_STD * NormalDist().inv_cdf((k + 0.5) / 256)) for k in range(256)],
    np.uint8,
)  # byte -> 128 + quantised Gaussian


def _pose(robot_pose: RobotPose) -> tuple[float, float, float]:
    if isinstance(robot_pose, Pose2D):
        return robot_pose.x, robot_pose.y, robot_pose.yaw
    x, y, yaw = (float(v) for v in robot_pose)
    return x, y, yaw


@dataclass(frozen=True, eq=False)
class FloorTexture:
    """A world-fixed floor image.

    ``image`` is BGR uint8 (rows, cols, 3); ``world_to_texel`` (2, 3) maps floor points
    ``(x, y, 1)`` (m, ``map``) to texel coordinates (col, row) with texel centres at integers;
    row increases with y.
    """

    image: np.ndarray
    world_to_texel: np.ndarray

    def texel_to_world(self) -> np.ndarray:
        """The inverse affine as a 3x3 homogeneous matrix, texel (col, row, 1) -> (x, y, 1)."""
        a = np.vstack([self.world_to_texel, [0.0, 0.0, 1.0]])
        return np.linalg.inv(a)


def make_floor_texture(
    floor: Floor,
    bounds: tuple[float, float, float, float],
    rng: np.random.Generator,
    faces: Faces | None = None,
) -> FloorTexture:
    """A carpet-like floor texture, fixed in the world.

    Base colour times a brightness gradient (``floor.gradient``: fraction per metre along x, y
    from the bounds' centre) times soft shadows (``floor.shadows``: up to ``SHADOW_DEPTH`` darker
    within ``SHADOW_M`` of the faces, by a distance transform), plus per-texel luminance noise of
    std ``floor.texture`` (Gaussian, blurred by 0.7 texel for a carpet look, rescaled to that std).

    Parameters
    ----------
    floor
        The world's floor section.
    bounds
        (xmin, ymin, xmax, ymax) in m, ``map``; one texel is ``floor.texture_scale`` m.
    rng
        Source of the texture noise.
    faces
        Faces that cast shadows. The texture does not change with time, so only faces always
        present (``t0 = -inf``, ``t1 = inf``) do.

    Returns
    -------
    FloorTexture
        The image and its world -> texel affine.
    """
    xmin, ymin, xmax, ymax = bounds
    s = floor.texture_scale
    w, h = max(1, math.ceil((xmax - xmin) / s)), max(1, math.ceil((ymax - ymin) / s))
    if max(w, h) >= 32767:
        raise ValueError(f"floor texture of {w}x{h} texels is too large; raise texture_scale")
    xs = xmin + (np.arange(w) + 0.5) * s - 0.5 * (xmin + xmax)
    ys = ymin + (np.arange(h) + 0.5) * s - 0.5 * (ymin + ymax)
    gx, gy = floor.gradient
    shade = np.clip(1.0 + gx * xs[None, :] + gy * ys[:, None], 0.0, None).astype(np.float32)
    to_texel = np.array([[1 / s, 0.0, -xmin / s - 0.5], [0.0, 1 / s, -ymin / s - 0.5]])
    if floor.shadows and faces is not None:
        shade *= _shadows(faces, to_texel, (h, w), s)
    img = np.asarray(floor.colour.bgr(), np.float32)[None, None, :] * shade[..., None]
    if floor.texture > 0:
        noise = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 0.7)
        img = img + (floor.texture / max(float(noise.std()), 1e-6)) * noise[..., None]
    return FloorTexture(np.clip(img + 0.5, 0, 255).astype(np.uint8), to_texel)


def _shadows(faces: Faces, to_texel: np.ndarray, shape: tuple[int, int], s: float) -> np.ndarray:
    """Brightness factor (rows, cols) darkening the floor near the always-present faces."""
    lines = np.full(shape, 255, np.uint8)
    fixed = np.isinf(faces.t0) & np.isinf(faces.t1)
    ends = faces.seg[fixed].reshape(-1, 2) @ to_texel[:, :2].T + to_texel[:, 2]
    for a, b in (ends * (1 << SHIFT)).round().astype(np.int64).reshape(-1, 2, 2):
        cv2.line(lines, tuple(a.tolist()), tuple(b.tolist()), 0, 1, cv2.LINE_8, SHIFT)
    dist_m = cv2.distanceTransform(lines, cv2.DIST_L2, 5) * s
    near = np.clip(1.0 - dist_m / SHADOW_M, 0.0, 1.0)
    return (1.0 - SHADOW_DEPTH * near * near).astype(np.float32)


@dataclass(frozen=True, eq=False)
class _Scene:
    """Faces prepared once for drawing: pieces <= PIECE_M and the closed groups (obstacles)."""

    p0: np.ndarray  # (m, 2) piece start, m
    p1: np.ndarray  # (m, 2) piece end, m
    face: np.ndarray  # (m,) index of the face a piece belongs to
    first: np.ndarray  # (m,) bool: the piece starts its face
    last: np.ndarray  # (m,) bool: the piece ends its face
    prev: np.ndarray  # (n,) the face of the same owner ending where a face starts, or -1
    next: np.ndarray  # (n,) the face of the same owner starting where a face ends, or -1
    normal: np.ndarray  # (n, 2) unit normal per face (outward for closed groups)
    jitter: np.ndarray  # (n,) fixed brightness factor per face
    groups: tuple[tuple[np.ndarray, np.ndarray, float], ...]  # (faces, polygon f32, height)


def _prepare(faces: Faces) -> _Scene:
    seg = faces.seg
    d = seg[:, 2:] - seg[:, :2]
    length = np.hypot(d[:, 0], d[:, 1])
    normal = np.stack([d[:, 1], -d[:, 0]], axis=1) / np.maximum(length, 1e-12)[:, None]
    same = faces.owner[:, None] == faces.owner[None, :]
    joins = same & (np.abs(seg[:, None, :2] - seg[None, :, 2:]).max(-1) < 1e-9)  # [i, j]: j -> i
    np.fill_diagonal(joins, False)
    prev = np.where(joins.any(1), joins.argmax(1), -1)
    nxt = np.where(joins.any(0), joins.argmax(0), -1)
    groups = []
    for owner in np.unique(faces.owner):
        idx = np.flatnonzero(faces.owner == owner)
        if len(idx) < 3 or not np.array_equal(prev[idx], np.roll(idx, 1)):
            continue  # not a closed chain
        poly = seg[idx, :2]
        area = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
        normal[idx] *= 1.0 if area > 0 else -1.0  # (dy, -dx) is outward for counter-clockwise
        groups.append((idx, poly.astype(np.float32), float(faces.height[idx].max())))
    n = np.maximum(np.ceil(length / PIECE_M).astype(int), 1)
    face = np.repeat(np.arange(len(seg)), n)
    k = np.arange(len(face)) - np.repeat(np.cumsum(n) - n, n)
    a0, a1 = (k / n[face])[:, None], ((k + 1) / n[face])[:, None]
    p0, p1 = seg[face, :2] + a0 * d[face], seg[face, :2] + a1 * d[face]
    jitter = 1.0 + FACE_JITTER * np.random.default_rng(7).standard_normal(len(seg))
    return _Scene(p0, p1, face, k == 0, k == n[face] - 1, prev, nxt, normal, jitter, tuple(groups))


def _clip_near(poly: np.ndarray) -> np.ndarray | None:
    """Sutherland-Hodgman clip of a camera-frame polygon (k, 3) to ``Zc > NEAR_M``."""
    out = []
    for a, b in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        if a[2] > NEAR_M:
            out.append(a)
        if (a[2] > NEAR_M) != (b[2] > NEAR_M):
            out.append(a + (NEAR_M - a[2]) / (b[2] - a[2]) * (b - a))
    return np.array(out) if len(out) >= 3 else None


def _inset_half_pixel(uv: np.ndarray, outline: np.ndarray) -> np.ndarray:
    """Move the ``outline`` edges (k, m) of polygons (k, m, 2) inwards by ``0.5 max(|nx|, |ny|)``.

    ``cv2.fillPoly`` fills the pixel centres inside a polygon and also draws its edges as
    8-connected lines, which grows it by half a pixel along the minor axis of each edge. Insetting
    the edges of an object's outline by that much cancels the growth (measured on random quads: a
    bias of 0.00 px instead of 0.48 px); edges shared with a neighbour of the same object keep
    the growth, so no seam opens between them. Edge i runs from vertex i to i + 1. Polygons too
    thin for the inset (an edge would reverse) are left as they are.
    """
    e = np.roll(uv, -1, axis=1) - uv
    length = np.maximum(np.hypot(e[..., 0], e[..., 1]), 1e-12)
    area = np.sum(uv[..., 0] * e[..., 1] - uv[..., 1] * e[..., 0], 1)  # twice the signed area
    n = np.stack([-e[..., 1], e[..., 0]], -1) / length[..., None] * np.sign(area)[:, None, None]
    c = np.sum(n * uv, -1) + 0.5 * np.abs(n).max(-1) * outline  # edge lines n . x = c, inset
    nm, cm = np.roll(n, 1, axis=1), np.roll(c, 1, axis=1)  # the edge before each vertex
    det = nm[..., 0] * n[..., 1] - nm[..., 1] * n[..., 0]
    ok = np.abs(det) > 1e-6
    safe = np.where(ok, det, 1.0)
    x = np.stack(
        [(cm * n[..., 1] - nm[..., 1] * c) / safe, (nm[..., 0] * c - cm * n[..., 0]) / safe], -1
    )
    x = np.where(ok[..., None], x, uv + (c - np.sum(n * uv, -1))[..., None] * n)
    kept = np.sum((np.roll(x, -1, axis=1) - x) * e, -1) > 0
    return np.where(kept.all(1)[:, None, None], x, uv)


class CameraModel:
    """A camera of a :class:`~occfuse.sim.world.CameraSpec`: projection and rendering.

    The constructor checks that the radial map of eq. 1-3 is monotone on the image (raises
    ``ValueError`` if the distortion folds over inside it) and precomputes the remap maps, the
    ideal canvas and the sky rows (ideal rows whose rays do not hit the floor in front).
    """

    def __init__(self, spec: CameraSpec) -> None:
        self.spec = spec
        w, h = spec.width, spec.height
        self.cx = (w - 1) / 2.0 if spec.cx is None else float(spec.cx)
        self.cy = (h - 1) / 2.0 if spec.cy is None else float(spec.cy)
        dist = spec.distortion
        self.uc = (w - 1) / 2.0 if dist.uc is None else float(dist.uc)
        self.vc = (h - 1) / 2.0 if dist.vc is None else float(dist.vc)
        self._c = np.array([self.uc, self.vc])
        self.coef = (float(dist.p1), float(dist.p2), float(dist.p3))
        self.k = np.array([[spec.fx, 0.0, self.cx], [0.0, spec.fy, self.cy], [0.0, 0.0, 1.0]])
        corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]])
        self.r_image = float(np.hypot(*(corners - self._c).T).max())
        self._r_hi = self._monotone_radius()
        self.pitch = math.radians(spec.pitch_deg)
        #: ideal row of the horizon, ``cy - fy tan(theta)``; the floor is below it (larger v)
        self.horizon_v = self.cy - spec.fy * math.tan(self.pitch)
        self._init_canvas()
        self._scene: tuple[Faces, _Scene] | None = None
        self._plumb_bob: np.ndarray | None = None

    # ---- distortion (eq. 1-3) --------------------------------------------------------------

    def _g(self, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ideal radius g(r) of observed radius r and its derivative g'(r) (eq. 1-3 radially)."""
        p1, p2, p3 = self.coef
        s = r * r
        return r * (1 + s * (p1 + s * (p2 + s * p3))), 1 + s * (3 * p1 + s * (5 * p2 + s * 7 * p3))

    def _monotone_radius(self) -> float:
        """Largest radius (<= 4x the image's) where g is monotone; ValueError inside the image."""
        p1, p2, p3 = self.coef
        roots = np.roots([7 * p3, 5 * p2, 3 * p1, 1.0]) if any(self.coef) else np.array([])
        s = [z.real for z in roots if abs(z.imag) <= 1e-7 * abs(z) and z.real > 0]  # g'(r) = 0
        r_fold = math.sqrt(min(s)) if s else math.inf
        if (self._g(np.linspace(0.0, self.r_image, 2001))[1] <= 0).any():  # belt and braces
            r_fold = min(r_fold, self.r_image)
        if r_fold <= self.r_image:
            raise ValueError(
                f"camera distortion p1={p1:g}, p2={p2:g}, p3={p3:g} folds over at radius "
                f"{r_fold:.1f} px, inside the image (corner radius {self.r_image:.1f} px); "
                "use smaller coefficients"
            )
        return min(0.999 * r_fold, 4.0 * self.r_image)

    def undistort_points(self, uv: np.ndarray) -> np.ndarray:
        """The paper's eq. 1-3: observed pixels (n, 2) -> the ideal pixels they show (n, 2)."""
        rel = np.asarray(uv, float) - self._c
        d = np.sum(rel * rel, axis=-1, keepdims=True)
        p1, p2, p3 = self.coef
        return rel * (1 + d * (p1 + d * (p2 + d * p3))) + self._c

    def distort_points(self, ideal: np.ndarray) -> np.ndarray:
        """Inverse of eq. 1-3: ideal pixels (n, 2) -> observed pixels (n, 2).

        Solves ``g(r) = |ideal - (uc, vc)|`` for the observed radius r by Newton's method kept
        inside a bisection bracket (vectorised; converges for any monotone g). NaN where the
        ideal radius lies beyond g of 4x the image's corner radius (far outside the image).
        """
        rel = np.asarray(ideal, float).reshape(-1, 2) - self._c
        ri = np.hypot(rel[:, 0], rel[:, 1])
        if not any(self.coef):
            return rel + self._c
        ok = ri <= float(self._g(np.array(self._r_hi))[0])
        target = ri[ok]
        lo, hi = np.zeros_like(target), np.full_like(target, self._r_hi)
        r = np.minimum(target, self._r_hi)
        for _ in range(100):
            f, fp = self._g(r)
            f -= target
            if np.all(np.abs(f) <= 1e-11 * (1.0 + target)):
                break
            lo, hi = np.where(f < 0, r, lo), np.where(f > 0, r, hi)
            step = r - f / fp
            r = np.where((step > lo) & (step < hi), step, 0.5 * (lo + hi))
        else:
            raise RuntimeError("inverting the radial distortion (eq. 1-3) did not converge")
        scale = np.full_like(ri, np.nan)
        scale[ok] = np.divide(r, target, out=np.ones_like(r), where=target > 0)
        return rel * scale[:, None] + self._c

    def _init_canvas(self) -> None:
        w, h = self.spec.width, self.spec.height
        grid = np.stack(np.meshgrid(np.arange(w, dtype=float), np.arange(h, dtype=float)), -1)
        ideal = self.undistort_points(grid.reshape(-1, 2)).reshape(h, w, 2)
        lo = np.floor(ideal.reshape(-1, 2).min(0)).astype(int) - 2
        hi = np.ceil(ideal.reshape(-1, 2).max(0)).astype(int) + 3
        if not any(self.coef):
            lo, hi = np.array([0, 0]), np.array([w, h])
        self.origin = (int(lo[0]), int(lo[1]))  # ideal pixel of the canvas' pixel (0, 0)
        self.canvas_size = (int(hi[0] - lo[0]), int(hi[1] - lo[1]))  # (width, height)
        if self.canvas_size[0] * self.canvas_size[1] > 16 * w * h:
            raise ValueError("camera distortion too strong: the ideal image is > 16x the image")
        self._k_canvas = self.k - np.array([[0, 0, lo[0]], [0, 0, lo[1]], [0, 0, 0]])
        # the canvas' view frustum: inward normals (3, 4) of its side planes, camera frame
        ax0, ay0 = (lo - 0.5 - [self.cx, self.cy]) / [self.spec.fx, self.spec.fy]
        ax1, ay1 = (hi - 0.5 - [self.cx, self.cy]) / [self.spec.fx, self.spec.fy]
        self._frustum = np.array(
            [[1.0, 0.0, -ax0], [-1.0, 0.0, ax1], [0.0, 1.0, -ay0], [0.0, -1.0, ay1]]
        ).T
        self._maps = None
        if any(self.coef):
            m = (ideal - lo).astype(np.float32)
            self._maps = cv2.convertMaps(m[..., 0], m[..., 1], cv2.CV_16SC2)
        n_sky = math.floor(self.horizon_v - lo[1]) + 1
        self._n_sky = int(np.clip(n_sky, 0, self.canvas_size[1]))

    def _warp(self, canvas: np.ndarray) -> np.ndarray:
        """Resample an ideal canvas into the observed image (the distortion, eq. 1-3)."""
        if self._maps is None:
            return canvas
        return cv2.remap(
            canvas, self._maps[0], self._maps[1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )

    # ---- geometry ---------------------------------------------------------------------------

    def camera_pose(self, robot_pose: RobotPose) -> tuple[np.ndarray, np.ndarray]:
        """The camera optical frame in ``map``: ``R`` (3, 3) world-from-camera, ``t`` (3,) m."""
        x, y, yaw = _pose(robot_pose)
        m = self.spec.mount
        psi = yaw + m.yaw
        fwd = np.array([math.cos(psi), math.sin(psi), 0.0])
        left = np.array([-math.sin(psi), math.cos(psi), 0.0])
        st, ct = math.sin(self.pitch), math.cos(self.pitch)
        z_c = ct * fwd - st * np.array([0.0, 0.0, 1.0])
        y_c = -(st * fwd + ct * np.array([0.0, 0.0, 1.0]))
        rot = np.column_stack([-left, y_c, z_c])
        c, s = math.cos(yaw), math.sin(yaw)
        t = np.array([x + c * m.x - s * m.y, y + s * m.x + c * m.y, m.z])
        return rot, t

    def project(
        self, points_world: np.ndarray, robot_pose: RobotPose
    ) -> tuple[np.ndarray, np.ndarray]:
        """Observed pixels of world points.

        Parameters
        ----------
        points_world
            (n, 3) points in ``map``, m.
        robot_pose
            The robot's pose (x, y, yaw).

        Returns
        -------
        uv
            (n, 2) float64 observed pixels: the ideal pinhole pixel, then eq. 1-3 inverted.
            NaN for points not in front of the camera (or far outside the image).
        valid
            (n,) bool: in front of the camera and inside the image.
        """
        rot, t = self.camera_pose(robot_pose)
        pc = (np.asarray(points_world, float).reshape(-1, 3) - t) @ rot
        front = pc[:, 2] > 0
        z = np.where(front, pc[:, 2], np.nan)
        ideal = np.stack(
            [self.spec.fx * pc[:, 0] / z + self.cx, self.spec.fy * pc[:, 1] / z + self.cy], axis=1
        )
        uv = np.full_like(ideal, np.nan)
        uv[front] = self.distort_points(ideal[front])
        w, h = self.spec.width, self.spec.height
        with np.errstate(invalid="ignore"):
            inside = (uv[:, 0] >= -0.5) & (uv[:, 0] <= w - 0.5)
            inside &= (uv[:, 1] >= -0.5) & (uv[:, 1] <= h - 0.5)
        return uv, front & inside

    # ---- rendering --------------------------------------------------------------------------

    def render(
        self,
        robot_pose: RobotPose,
        faces: Faces,
        present: np.ndarray,
        floor_texture: FloorTexture,
        gain: float = 1.0,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """Render what the camera sees from ``robot_pose``.

        The ideal pinhole image is the ceiling colour, the floor texture warped by the floor
        homography below the horizon, then the faces: vertical quads from z = 0 to their height,
        split into pieces <= ``PIECE_M``, clipped at ``Zc > NEAR_M`` (Sutherland-Hodgman) and
        painted far to near with ``cv2.fillPoly`` (``shift`` = ``SHIFT``) into a layer of
        ``SUPER`` x ``SUPER`` sub-pixels, anti-aliased by box-averaging; a closed obstacle seen
        from outside has its back faces culled and its top face painted just after its nearest
        side. Faces are shaded
        ``0.65 + 0.35 |cos|`` of the angle between their normal and the ray to their middle,
        times a fixed per-face variation of std ``FACE_JITTER``. That image is distorted
        (eq. 1-3, one ``cv2.remap``), multiplied by ``gain``, given Gaussian sensor noise of std
        ``SENSOR_NOISE_STD`` when ``rng`` is given, and clipped to 0..255 once (a saturated
        pixel reads 255). Gain and noise act on the sensor's pixels, after the distortion, so
        the noise stays uncorrelated between pixels.

        Parameters
        ----------
        robot_pose
            The robot's pose (x, y, yaw) in ``map``.
        faces
            The world's vertical faces (:func:`occfuse.sim.world.faces`). Prepared once per
            ``Faces`` object and cached, so pass the same object every frame.
        present
            (n_faces,) bool, the faces to draw (present now, not glass).
        floor_texture
            From :func:`make_floor_texture`.
        gain
            Exposure factor.
        rng
            Source of the sensor noise; ``None`` for a noise-free image. The same generator
            state gives the same image.

        Returns
        -------
        numpy.ndarray
            BGR uint8, (height, width, 3).
        """
        rot, t = self.camera_pose(robot_pose)
        wc, hc = self.canvas_size
        canvas = np.empty((hc, wc, 3), np.uint8)
        canvas[: self._n_sky] = CEILING_BGR
        if self._n_sky < hc:
            self._draw_floor(canvas[self._n_sky :], rot, t, floor_texture)
        if len(faces.seg) and np.any(present):
            canvas = self._draw_faces(canvas, rot, t, faces, np.asarray(present, bool))
        return self._expose(self._warp(canvas), gain, rng)

    @staticmethod
    def _expose(img: np.ndarray, gain: float, rng: np.random.Generator | None) -> np.ndarray:
        """``clip(gain * img + noise, 0, 255)``, the noise rounded Gaussian from ``rng``."""
        if rng is None:
            return img if gain == 1.0 else cv2.convertScaleAbs(img, alpha=float(gain))
        # one random byte per sample through a 256-entry inverse-CDF table (a quantised
        # Gaussian, offset by 128): several times faster than rng.normal on a frame
        b = np.frombuffer(rng.bytes(img.size), np.uint8).reshape(img.shape)
        return cv2.addWeighted(img, float(gain), cv2.LUT(b, _NOISE_128), 1.0, -128.0)

    def _draw_floor(
        self, dst: np.ndarray, rot: np.ndarray, t: np.ndarray, tex: FloorTexture
    ) -> None:
        """Warp the floor texture into the canvas rows below the horizon (``dst``, in place)."""
        rc = rot.T
        floor_to_cam = np.column_stack([rc[:, 0], rc[:, 1], -rc @ t])
        shift = np.array([[1.0, 0, 0], [0, 1.0, -self._n_sky], [0, 0, 1.0]])
        hom = shift @ self._k_canvas @ floor_to_cam @ tex.texel_to_world()
        cv2.warpPerspective(
            tex.image,
            hom,
            (dst.shape[1], dst.shape[0]),
            dst=dst,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REFLECT_101,
        )

    def _prepared(self, faces: Faces) -> _Scene:
        if self._scene is None or self._scene[0] is not faces:
            self._scene = (faces, _prepare(faces))
        return self._scene[1]

    def _to_layer(self, pc: np.ndarray, outline: np.ndarray | None = None) -> np.ndarray:
        """Camera-frame polygons (k, m, 3), Zc > 0 -> fixed-point face-layer polygons (k, m, 2).

        The face layer has ``SUPER`` x ``SUPER`` sub-pixels per canvas pixel. ``cv2.fillPoly``
        rounds vertex rows to whole rows (``shift`` refines only the columns of the fill) and
        draws each edge as a Bresenham line between rounded vertices, so its precision is half
        a (sub-)pixel. ``outline`` (k, m) marks the edges to inset (:func:`_inset_half_pixel`).
        """
        k = self._k_canvas
        uv = np.stack(
            [
                k[0, 0] * pc[..., 0] / pc[..., 2] + k[0, 2],
                k[1, 1] * pc[..., 1] / pc[..., 2] + k[1, 2],
            ],
            axis=-1,
        )
        uv = SUPER * uv + 0.5 * (SUPER - 1)  # sub-pixel centres at integers
        if outline is not None:
            uv = _inset_half_pixel(uv, outline)
        return np.clip(np.round(uv * (1 << SHIFT)), -(2**30), 2**30).astype(np.int32)

    def _draw_faces(
        self, canvas: np.ndarray, rot: np.ndarray, t: np.ndarray, faces: Faces, present: np.ndarray
    ) -> np.ndarray:
        """The canvas with the faces painted over it, far to near (painter's algorithm).

        Faces are filled into a BGRA layer of ``SUPER`` x ``SUPER`` sub-pixels per pixel, which is
        box-averaged to the canvas (anti-aliased edges) and laid over the floor and ceiling.
        Measured against exact coverage: edges within 0.27 px, box corners within 0.1 px.
        """
        sc = self._prepared(faces)
        seen, tops = self._visible(sc, faces, present, t)
        mid = 0.5 * (faces.seg[:, :2] + faces.seg[:, 2:])
        ray = np.column_stack([mid, 0.5 * faces.height]) - t
        cos = np.abs(np.sum(sc.normal * ray[:, :2], 1)) / np.linalg.norm(ray, axis=1)
        colour = np.clip(faces.bgr * ((0.65 + 0.35 * cos) * sc.jitter)[:, None], 0, 255)
        capped = np.zeros(len(seen), bool)
        for idx, _, _ in tops:
            capped[idx] = True
        polys, side_keys, faces_of = self._sides(sc, faces, seen, capped, rot, t)
        keys, cols = list(side_keys), list(colour[faces_of])
        for idx, poly, height in tops:
            own = side_keys[np.isin(faces_of, idx)]
            key = own.min() - 1e-6 if len(own) else np.hypot(*(poly - t[:2]).T).min()
            top = (np.column_stack([poly, np.full(len(poly), height)]) - t) @ rot
            clipped = _clip_near(top)
            if clipped is not None:
                whole = bool((top[:, 2] > NEAR_M).all())
                outline = (~seen[idx])[None].astype(float) if whole else None
                polys.append(self._to_layer(clipped[None], outline)[0])
                keys.append(key)
                shade = 0.65 + 0.35 * (t[2] - height) / np.linalg.norm(top.mean(0))
                cols.append(np.clip(faces.bgr[idx[0]] * shade * sc.jitter[idx[0]], 0, 255))
        if polys:
            order = np.argsort(-np.asarray(keys), kind="stable")
            self._composite(canvas, [polys[i] for i in order], [cols[i] for i in order])
        return canvas

    @staticmethod
    def _composite(canvas: np.ndarray, polys: list[np.ndarray], cols: list[np.ndarray]) -> None:
        """Fill ``polys`` in turn into a BGRA sub-pixel layer over the canvas box they cover,
        average it down and lay it over ``canvas`` (in place; premultiplied "over")."""
        n = SUPER
        lo = np.min([p.min(0) for p in polys], axis=0) >> SHIFT
        hi = (np.max([p.max(0) for p in polys], axis=0) >> SHIFT) + 1
        x0, y0 = max(int(lo[0]) // n, 0), max(int(lo[1]) // n, 0)
        x1 = min(-(-int(hi[0]) // n), canvas.shape[1])
        y1 = min(-(-int(hi[1]) // n), canvas.shape[0])
        if x1 <= x0 or y1 <= y0:
            return
        small = np.zeros((n * (y1 - y0), n * (x1 - x0), 4), np.uint8)
        off = np.array([n * x0, n * y0]) << SHIFT
        for poly, col in zip(polys, cols, strict=True):
            cv2.fillPoly(small, [poly - off], [*col.tolist(), 255.0], cv2.LINE_8, SHIFT)
        while small.shape[0] > y1 - y0:  # box-average 2x2 at a time: OpenCV's fast path
            small = cv2.resize(
                small, (small.shape[1] // 2, small.shape[0] // 2), interpolation=cv2.INTER_AREA
            )
        clear = cv2.cvtColor(255 - small[..., 3], cv2.COLOR_GRAY2BGR)
        box = canvas[y0:y1, x0:x1]
        box[:] = cv2.add(
            cv2.multiply(box, clear, scale=1 / 255), cv2.cvtColor(small, cv2.COLOR_BGRA2BGR)
        )

    def _sides(
        self,
        sc: _Scene,
        faces: Faces,
        seen: np.ndarray,
        capped: np.ndarray,
        rot: np.ndarray,
        t: np.ndarray,
    ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
        """Layer polygons of the visible side pieces, their depth keys and their faces."""
        keep = np.flatnonzero(seen[sc.face])
        f = sc.face[keep]
        p0, p1, z = sc.p0[keep], sc.p1[keep], faces.height[f]
        zero = np.zeros_like(z)
        quads = np.stack(
            [
                np.column_stack([p0, zero]),
                np.column_stack([p1, zero]),
                np.column_stack([p1, z]),
                np.column_stack([p0, z]),
            ],
            axis=1,
        )
        pc = (quads - t) @ rot
        inview = ((pc @ self._frustum).max(1) >= 0).all(1)  # not wholly outside a side plane
        keep, f, pc = keep[inview], f[inview], pc[inview]
        # outline edges: bottom, end side, top, start side (not those shared within an object)
        joined_next = (sc.next[f] >= 0) & seen[np.maximum(sc.next[f], 0)]
        joined_prev = (sc.prev[f] >= 0) & seen[np.maximum(sc.prev[f], 0)]
        outline = np.stack(
            [
                np.ones(len(f), bool),
                sc.last[keep] & ~joined_next,
                ~capped[f],
                sc.first[keep] & ~joined_prev,
            ],
            axis=1,
        ).astype(float)
        dist = np.hypot(*(0.5 * (sc.p0[keep] + sc.p1[keep]) - t[:2]).T)
        ahead = (pc[..., 2] > NEAR_M).all(1)
        polys: list[np.ndarray] = list(self._to_layer(pc[ahead], outline[ahead]))
        order = [np.flatnonzero(ahead)]
        for i in np.flatnonzero((pc[..., 2] > NEAR_M).any(1) & ~ahead):
            clipped = _clip_near(pc[i])
            if clipped is not None:
                polys.append(self._to_layer(clipped[None])[0])
                order.append(np.array([i]))
        sel = np.concatenate(order)
        return polys, dist[sel], f[sel]

    @staticmethod
    def _visible(
        sc: _Scene, faces: Faces, present: np.ndarray, t: np.ndarray
    ) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, float]]]:
        """Faces to draw (back faces of closed obstacles seen from outside culled) and the tops."""
        seen = present.copy()
        tops = []
        for idx, poly, height in sc.groups:
            if not present[idx].all():
                continue
            if cv2.pointPolygonTest(poly, (float(t[0]), float(t[1])), False) >= 0:
                continue  # inside a closed polygon: a room, every wall seen from inside
            mid = 0.5 * (faces.seg[idx, :2] + faces.seg[idx, 2:])
            seen[idx] = np.sum((t[:2] - mid) * sc.normal[idx], 1) > 0
            if t[2] > height:
                tops.append((idx, poly.astype(float), height))
        return seen, tops

    # ---- calibration ------------------------------------------------------------------------

    def camera_info(self, stamp_ns: int) -> CameraInfo:
        """``sensor_msgs/CameraInfo``: K of the ideal pinhole and a fitted ``plumb_bob`` D.

        ``D = (k1, k2, 0, 0, k3)`` is the least-squares fit of OpenCV's radial model (ideal ->
        observed, in normalised coordinates about (cx, cy)) to eq. 1-3 over the image, so that
        ``cv2.undistortPoints(observed, K, D, P=K)`` gives the ideal pixels. Largest error over
        every pixel of a 320x240, fx = fy = 260 image (``tests/test_sim_camera.py``): 1e-5 px
        for p1 = +-3e-7; 3.4e-3 px for p1 = 1e-6, p2 = -5e-12. With zero distortion D is exactly
        zero. OpenCV's radial model is centred on (cx, cy), so a distortion centre elsewhere
        leaves a residual (0.25 px for (uc, vc) 5.5 and 7.5 px off the centre, p1 = 4e-7).
        """
        spec = self.spec
        p = np.hstack([self.k, np.zeros((3, 1))])
        return CameraInfo(
            stamp_ns,
            spec.frame_id,
            spec.width,
            spec.height,
            "plumb_bob",
            self.plumb_bob(),
            self.k.copy(),
            p,
        )

    def plumb_bob(self) -> np.ndarray:
        """The fitted ``plumb_bob`` coefficients ``(k1, k2, p1=0, p2=0, k3)``; see camera_info."""
        if self._plumb_bob is None:
            self._plumb_bob = self._fit_plumb_bob()
        return self._plumb_bob.copy()

    def _fit_plumb_bob(self) -> np.ndarray:
        if not any(self.coef):
            return np.zeros(5)
        w, h = self.spec.width, self.spec.height
        us = np.unique(np.r_[np.arange(0, w, 4), w - 1]).astype(float)
        vs = np.unique(np.r_[np.arange(0, h, 4), h - 1]).astype(float)
        obs = np.stack(np.meshgrid(us, vs), -1).reshape(-1, 2)
        ideal = self.undistort_points(obs)
        f = np.array([self.spec.fx, self.spec.fy])
        n = (ideal - [self.cx, self.cy]) / f
        r2 = np.sum(n * n, 1)[:, None]
        a = (f * n)[..., None] * np.stack([r2, r2**2, r2**3], -1)  # (m, 2, 3)
        k, *_ = np.linalg.lstsq(a.reshape(-1, 3), (obs - ideal).reshape(-1), rcond=None)
        return np.array([k[0], k[1], 0.0, 0.0, k[2]])


LINE_WIDTH_PX = 3.0  #: width of the calibration pattern's lines in the ideal image


def render_calibration_pattern(spec: CameraSpec, spacing_px: int = 20) -> np.ndarray:
    """The paper's Fig. 2 seen through ``spec``'s distortion, BGR uint8 (height, width, 3).

    In the ideal image: black lines ``LINE_WIDTH_PX`` wide (exactly box-filtered, so
    anti-aliased) on white, vertical ones at ``u = cx + k spacing_px`` and horizontal ones at
    ``v = cy + k spacing_px``; then distorted with the same remap as :meth:`CameraModel.render`.
    Correcting detected line pixels with the true eq. 1-3 makes the lines straight again.
    """
    model = CameraModel(spec)
    (ox, oy), (wc, hc) = model.origin, model.canvas_size

    def cover(coord: np.ndarray, centre: float) -> np.ndarray:
        d = np.abs((coord - centre + 0.5 * spacing_px) % spacing_px - 0.5 * spacing_px)
        return np.clip(0.5 * LINE_WIDTH_PX + 0.5 - d, 0.0, 1.0)

    cols = cover(np.arange(wc) + float(ox), model.cx)
    rows = cover(np.arange(hc) + float(oy), model.cy)
    ideal = 255.0 * (1.0 - np.maximum(cols[None, :], rows[:, None]))
    gray = model._warp(np.round(ideal).astype(np.uint8))
    return cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)


def calibration_truth(spec: CameraSpec) -> dict[str, Any]:
    """The true camera parameters for a ``*.truth.yaml`` file (plain ints and floats).

    Keys: ``width``, ``height``, ``fx``, ``fy``, ``cx``, ``cy``, ``uc``, ``vc``, ``p1``, ``p2``,
    ``p3`` (eq. 1-3, px), ``mount`` (x, y, z in m, yaw in rad), ``pitch_deg`` and ``pitch``
    (rad), ``plumb_bob`` (the fitted D of :meth:`CameraModel.camera_info`) and ``paper``: the
    floor parameters of eq. 4-7 (``delta_u``, ``delta_v`` px; ``X``, ``Y``, ``xcam``, ``ycam``
    m; ``alpha``, ``omega_offset`` rad), exact for the pinhole geometry.

    Derivation (no roll; h = mount.z, θ = pitch, α = mount.yaw). Take the camera-aligned floor
    frame of the paper (x right, y forward along the camera's heading). A floor point at right
    offset R and forward offset F from the camera's foot point has optical coordinates
    ``Xc = R``, ``Yc = h cosθ - F sinθ``, ``Zc = F cosθ + h sinθ``. With ``u' = u_i - uc``,
    ``v' = v_i - vc`` (the output of eq. 2-3: ideal pixel minus distortion centre) and

        Δu = cx - uc,    Δv = cy - vc - fy tanθ   (Δv: the horizon row, v' = Δv),

    ``v' - Δv = fy (Yc + Zc tanθ) / Zc = fy h / (cosθ Zc)``, so ``Zc = fy h / (cosθ (v' - Δv))``
    and

        F = (Zc - h sinθ) / cosθ = h fy / (cos²θ (v' - Δv)) - h tanθ,
        R = (u' - Δu) Zc / fx    = (u' - Δu) h fy / (fx cosθ (v' - Δv)).

    The image v axis points *down* (rows), so the floor is ``v' - Δv > 0`` (below the horizon),
    ``v' = Δv`` the horizon and ``v' < Δv`` the sky. Eq. 4-5,
    ``x0 = -(u' - Δu) X / (v' - Δv) + xcam`` and ``y0 = -Y / (v' - Δv) + ycam``, then hold
    exactly with

        X = -h fy / (fx cosθ),   Y = -h fy / cos²θ,
        xcam = -my cosα + mx sinα,   ycam = mx cosα + my sinα - h tanθ,

    where (xcam, ycam) is the camera's mount (mx, my on base_link) in the paper's robot frame
    (x right = -y_base, y forward = x_base) rotated by -α, plus the ``-h tanθ`` from the foot
    point. X and Y are negative because the paper's signs assume an upward v axis: the same
    equations hold with ``(v', Δv, X, Y) -> (-v', -Δv, -X, -Y)``, i.e. measuring v upwards
    gives ``X = h fy / (fx cosθ) > 0``, ``Y = h fy / cos²θ > 0`` and the floor at
    ``v' - Δv < 0`` (docs/PAPER-NOTES.md, eq. 4-5). Either way the floor is where
    ``-Y / (v' - Δv) > 0``. Eq. 6-7 then give the point in ``map`` with ``α = mount.yaw`` and the
    paper's robot heading ``ωrob = yaw + omega_offset``, ``omega_offset = -π/2`` (the paper's
    heading is that of its y axis). The tests check all of this to 1e-9 m.
    """
    model = CameraModel(spec)
    m, th = spec.mount, model.pitch
    h, fx, fy = m.z, spec.fx, spec.fy
    paper = {
        "delta_u": model.cx - model.uc,
        "delta_v": model.cy - model.vc - fy * math.tan(th),
        "X": -h * fy / (fx * math.cos(th)),
        "Y": -h * fy / math.cos(th) ** 2,
        "xcam": -m.y * math.cos(m.yaw) + m.x * math.sin(m.yaw),
        "ycam": m.x * math.cos(m.yaw) + m.y * math.sin(m.yaw) - h * math.tan(th),
        "alpha": m.yaw,
        "omega_offset": -math.pi / 2,
    }
    p1, p2, p3 = model.coef
    return {
        "width": int(spec.width),
        "height": int(spec.height),
        "fx": float(fx),
        "fy": float(fy),
        "cx": model.cx,
        "cy": model.cy,
        "uc": model.uc,
        "vc": model.vc,
        "p1": p1,
        "p2": p2,
        "p3": p3,
        "mount": {"x": float(m.x), "y": float(m.y), "z": float(m.z), "yaw": float(m.yaw)},
        "pitch_deg": float(spec.pitch_deg),
        "pitch": th,
        "plumb_bob": [float(v) for v in model.plumb_bob()],
        "paper": {k: float(v) for k, v in paper.items()},
    }
