"""Rendering frames of the world: the floor texture, the faces, the sensor's exposure.

:class:`FrameRenderer` draws the ideal pinhole image of a :class:`Canvas` (the undistorted
image, large enough for the ideal coordinates of every observed pixel): the ceiling colour,
the floor texture warped by the floor homography below the horizon, then the faces, painted
far to near. :class:`~occfuse.sim.camera.model.CameraModel` distorts it (eq. 1-3) and
:func:`expose` applies gain and sensor noise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import cv2
import numpy as np

from occfuse.sim.world import Faces, Floor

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


@dataclass(frozen=True, eq=False)
class Canvas:
    """The ideal pinhole image a frame is drawn into before the distortion.

    ``k`` is the camera matrix of the canvas (the camera's K with the principal point moved
    by the canvas origin), ``size`` its (width, height), ``n_sky`` the rows above the horizon
    (rays that do not hit the floor in front) and ``frustum`` (3, 4) the inward normals of its
    side planes in the camera frame.
    """

    k: np.ndarray
    size: tuple[int, int]
    n_sky: int
    frustum: np.ndarray


class FrameRenderer:
    """Draws the faces and the floor of the world into a :class:`Canvas`.

    The faces are prepared once per ``Faces`` object and cached, so pass the same object
    every frame.
    """

    def __init__(self, canvas: Canvas) -> None:
        self.canvas = canvas
        self._scene: tuple[Faces, _Scene] | None = None

    def draw(
        self,
        rot: np.ndarray,
        t: np.ndarray,
        faces: Faces,
        present: np.ndarray,
        floor_texture: FloorTexture,
    ) -> np.ndarray:
        """The ideal (undistorted) canvas seen from the camera at ``rot``, ``t``, BGR uint8.

        The ideal pinhole image is the ceiling colour, the floor texture warped by the floor
        homography below the horizon, then the faces: vertical quads from z = 0 to their height,
        split into pieces <= ``PIECE_M``, clipped at ``Zc > NEAR_M`` (Sutherland-Hodgman) and
        painted far to near with ``cv2.fillPoly`` (``shift`` = ``SHIFT``) into a layer of
        ``SUPER`` x ``SUPER`` sub-pixels, anti-aliased by box-averaging; a closed obstacle seen
        from outside has its back faces culled and its top face painted just after its nearest
        side. Faces are shaded
        ``0.65 + 0.35 |cos|`` of the angle between their normal and the ray to their middle,
        times a fixed per-face variation of std ``FACE_JITTER``.

        Parameters
        ----------
        rot, t
            The camera optical frame in ``map``: ``R`` (3, 3) world-from-camera, ``t`` (3,) m.
        faces
            The world's vertical faces (:func:`occfuse.sim.world.faces`).
        present
            (n_faces,) bool, the faces to draw (present now, not glass).
        floor_texture
            From :func:`make_floor_texture`.
        """
        wc, hc = self.canvas.size
        n_sky = self.canvas.n_sky
        canvas = np.empty((hc, wc, 3), np.uint8)
        canvas[:n_sky] = CEILING_BGR
        if n_sky < hc:
            self._draw_floor(canvas[n_sky:], rot, t, floor_texture)
        if len(faces.seg) and np.any(present):
            canvas = self._draw_faces(canvas, rot, t, faces, np.asarray(present, bool))
        return canvas

    def _draw_floor(
        self, dst: np.ndarray, rot: np.ndarray, t: np.ndarray, tex: FloorTexture
    ) -> None:
        """Warp the floor texture into the canvas rows below the horizon (``dst``, in place)."""
        rc = rot.T
        floor_to_cam = np.column_stack([rc[:, 0], rc[:, 1], -rc @ t])
        shift = np.array([[1.0, 0, 0], [0, 1.0, -self.canvas.n_sky], [0, 0, 1.0]])
        hom = shift @ self.canvas.k @ floor_to_cam @ tex.texel_to_world()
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
        k = self.canvas.k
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
        inview = ((pc @ self.canvas.frustum).max(1) >= 0).all(1)  # not wholly outside a side plane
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


def expose(img: np.ndarray, gain: float, rng: np.random.Generator | None) -> np.ndarray:
    """``clip(gain * img + noise, 0, 255)``, the noise rounded Gaussian from ``rng``.

    Gaussian sensor noise of std ``SENSOR_NOISE_STD`` when ``rng`` is given (``None``: no
    noise); the same generator state gives the same image.
    """
    if rng is None:
        return img if gain == 1.0 else cv2.convertScaleAbs(img, alpha=float(gain))
    # one random byte per sample through a 256-entry inverse-CDF table (a quantised
    # Gaussian, offset by 128): several times faster than rng.normal on a frame
    b = np.frombuffer(rng.bytes(img.size), np.uint8).reshape(img.shape)
    return cv2.addWeighted(img, float(gain), cv2.LUT(b, _NOISE_128), 1.0, -128.0)
