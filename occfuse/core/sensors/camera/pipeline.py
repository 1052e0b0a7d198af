"""The per-image camera pipeline of the paper's Section II, as pure functions on arrays.

- :mod:`.geometry`: distortion (eq. 1-3), inverse perspective (eq. 4-7), the pixel/cell lookup;
- :mod:`.profiles`: colour probability profiles (eq. 11-13);
- :mod:`.visibility`: post-processing along beams (eq. 14-15) into ranges;
- :mod:`.model`: the camera range model (eq. 16-17) into a log-odds grid.

:class:`CameraPipeline` joins them for one image: BGR -> per-pixel ``pOcc`` (rows below the
lookup's first row only) -> per-bin ``pOcc`` along the beams (each step's own pixels) -> ranges
-> the grid update; the per-cell ``pOcc`` of the robot-fixed bird's-eye grid is kept for the
debug views.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from occfuse.core.mapping import LogOddsMap
from occfuse.core.sensors.camera.geometry import (
    CameraGeometry,
    FloorLookup,
    base_to_paper,
    base_to_world,
    build_floor_lookup,
)
from occfuse.core.sensors.camera.model import CameraRangeModel, fit_xi, integrate_beams
from occfuse.core.sensors.camera.profiles import (
    CompiledProfile,
    GaussianProfile,
    HistogramProfile,
    compile_profile,
    occupancy_image,
)
from occfuse.core.sensors.camera.visibility import BeamRanges, VisibilityParams, beam_ranges

__all__ = ["CameraPipeline", "FrameResult", "make_pipeline"]


@dataclass(frozen=True, eq=False)
class FrameResult:
    """One image's intermediate results (for debugging and the paper's Figs. 5-7)."""

    beams: BeamRanges
    fnew: np.ndarray  # (n_beams, n_steps) post-processed free probability along the beams
    pixels: np.ndarray  # (height - row0, width) float32 per-pixel pOcc
    lookup: FloorLookup

    @cached_property
    def cells(self) -> np.ndarray:
        """(rows, cols) float32 per-cell pOcc in the bird's-eye grid, NaN out of view (for the
        debug views only: the beams read their own bins, so a build never computes it)."""
        cells = self.lookup.to_cells(self.pixels)
        return np.where(self.lookup.in_view, cells, np.nan).astype(np.float32)


@dataclass(frozen=True, eq=False)
class CameraPipeline:
    """A camera's lookup, profile, visibility and range model: everything per image is here."""

    lookup: FloorLookup
    profile: CompiledProfile
    visibility: VisibilityParams = field(default_factory=VisibilityParams)
    model: CameraRangeModel = field(default_factory=CameraRangeModel)
    geometry: CameraGeometry | None = None

    def frame(self, bgr: np.ndarray) -> FrameResult:
        """Eq. 11-15 for one BGR uint8 image of the lookup's size."""
        lk = self.lookup
        p_pix = occupancy_image(bgr[lk.row0 :], self.profile)
        valid = lk.beam_valid
        p_beam = (lk.beam_matrix @ p_pix.ravel()).reshape(valid.shape)
        beams, fnew = beam_ranges(p_beam, valid, lk.beam_dist, self.visibility)
        return FrameResult(beams, fnew, p_pix, lk)

    def integrate(
        self, grid: LogOddsMap, bgr: np.ndarray, robot_pose: tuple[float, float, float]
    ) -> FrameResult:
        """Process one image taken at ``robot_pose`` (x, y, yaw in ``map``) into ``grid``."""
        res = self.frame(bgr)
        self.integrate_ranges(grid, res.beams, robot_pose)
        return res

    def integrate_ranges(
        self, grid: LogOddsMap, beams: BeamRanges, robot_pose: tuple[float, float, float]
    ) -> int:
        """Eq. 16-17: one frame's ranges into ``grid``; returns the beams used."""
        fx, fy = base_to_world(
            np.array(self.lookup.foot[0]), np.array(self.lookup.foot[1]), robot_pose
        )
        angles = self.lookup.beam_angles + robot_pose[2]
        return integrate_beams(
            grid, (float(fx), float(fy)), angles, beams.start, beams.range, beams.hit, self.model
        )


def make_pipeline(
    geom: CameraGeometry,
    profile: GaussianProfile | HistogramProfile,
    resolution: float = 0.05,
    max_range: float = 5.0,
    visibility: VisibilityParams | None = None,
    model: CameraRangeModel | None = None,
) -> CameraPipeline:
    """Build a :class:`CameraPipeline`: the lookup once, ξ(d) fitted from the floor parameters.

    ``model`` without explicit ``xi`` coefficients (the default ``CameraRangeModel()``) gets
    the quadratic of :func:`~occfuse.core.sensors.camera.model.fit_xi`.
    """
    lookup = build_floor_lookup(geom, resolution, max_range)
    _, foot_fwd = base_to_paper(
        np.array(lookup.foot[0]), np.array(lookup.foot[1]), geom.floor.alpha
    )
    xi = fit_xi(geom.floor, float(foot_fwd), max_range)
    base = model or CameraRangeModel()
    if base.xi == CameraRangeModel().xi:
        base = CameraRangeModel(xi, base.p_occ, base.p_free_min, base.weight)
    return CameraPipeline(
        lookup, compile_profile(profile), visibility or VisibilityParams(), base, geom
    )


def exposure_fault(floor_view: np.ndarray, brightness: tuple[float, float]) -> str | None:
    """``overexposed`` / ``underexposed`` when the mean brightness (0-255) of the part of a
    frame that shows the floor lies outside ``brightness``, else None.

    A burnt-out or black frame holds no colour to tell floor from obstacle, and its pixels
    would read as whatever the profile says of white or black: such frames are not integrated.
    """
    mean = float(floor_view.mean()) if floor_view.size else 128.0
    if mean > brightness[1]:
        return "overexposed"
    if mean < brightness[0]:
        return "underexposed"
    return None
