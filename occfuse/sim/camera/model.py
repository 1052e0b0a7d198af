"""The simulated camera's optics: distortion (eq. 1-3), projection and the plumb_bob fit.

See :mod:`occfuse.sim.camera` for the conventions. The constructor builds the ideal canvas
and the ``cv2.remap`` maps of eq. 1-3 once; :meth:`CameraModel.render` draws a frame with
:class:`~occfuse.sim.camera.render.FrameRenderer`, then distorts and exposes it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Union

import cv2
import numpy as np

from occfuse.sim.camera.render import Canvas, FloorTexture, FrameRenderer, expose
from occfuse.sim.world import CameraSpec, Faces
from occfuse.types import CameraInfo, Pose2D

RobotPose = Union[Pose2D, Sequence[float], np.ndarray]  # noqa: UP007 (a runtime alias)


def _pose(robot_pose: RobotPose) -> tuple[float, float, float]:
    if isinstance(robot_pose, Pose2D):
        return robot_pose.x, robot_pose.y, robot_pose.yaw
    x, y, yaw = (float(v) for v in robot_pose)
    return x, y, yaw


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
        self._renderer = FrameRenderer(
            Canvas(self._k_canvas, self.canvas_size, self._n_sky, self._frustum)
        )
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

    def warp(self, canvas: np.ndarray) -> np.ndarray:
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

        The ideal pinhole image (:meth:`FrameRenderer.draw
        <occfuse.sim.camera.render.FrameRenderer.draw>`) is distorted (eq. 1-3, one
        ``cv2.remap``), multiplied by ``gain``, given Gaussian sensor noise of std
        ``SENSOR_NOISE_STD`` when ``rng`` is given, and clipped to 0..255 once (a saturated
        pixel reads 255; :func:`~occfuse.sim.camera.render.expose`). Gain and noise act on the
        sensor's pixels, after the distortion, so the noise stays uncorrelated between pixels.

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
            From :func:`~occfuse.sim.camera.render.make_floor_texture`.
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
        canvas = self._renderer.draw(rot, t, faces, present, floor_texture)
        return expose(self.warp(canvas), gain, rng)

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
