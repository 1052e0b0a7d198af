"""The calibration pattern (the paper's Fig. 2) and the camera's true parameters.

:func:`render_calibration_pattern` draws the line grid through the camera's distortion;
:func:`calibration_truth` gives the values a ``*.truth.yaml`` records, with the paper's floor
parameters (eq. 4-7) derived from the pinhole geometry.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from occfuse.sim.camera.model import CameraModel
from occfuse.sim.world import CameraSpec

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
    gray = model.warp(np.round(ideal).astype(np.uint8))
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
