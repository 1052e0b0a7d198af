"""Colour probability profiles: per-pixel occupancy from HSV (eq. 11-13 of the paper).

HSV components are in ``[0, 1]``; hue is circular (0 and 1 are the same red). From OpenCV's
``COLOR_BGR2HSV_FULL`` (8-bit ``H, S, V``): ``h = H / 256`` (OpenCV maps 360° onto 256 steps),
``s = S / 255``, ``v = V / 255``.

- :class:`GaussianProfile` (eq. 11-12): ``dif(x) = exp(-x² / 2σ²)``; the printed product is the
  probability that the colour is the *floor's* (free), so
  ``pOcc = 1 - dif(h-hr) dif(s-sr) dif(v-vr)`` with the hue difference wrapped to
  ``[-0.5, 0.5]`` (docs/PAPER-NOTES.md, eq. 11-12).
- :class:`HistogramProfile` (eq. 13): 20×20×20 counts ``f`` (free) and ``o`` (occupied);
  ``pOcc = o / (f + o)`` where ``f + o > 0``, else 1 (an unseen colour is an obstacle). The bin
  of a component ``x`` is ``min(floor(20 x), 19)`` (the printed ``ceil(20 x)`` would put 0 out
  of range and 1 at 20).

Both give a table over HSV bins (:meth:`table`) for the fast per-image path
:func:`occupancy_image`, which maps 8-bit HSV through per-channel look-ups to a flat bin index.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

BINS = 20  #: histogram bins per HSV component (the paper's 20×20×20)
GAUSS_BINS = 64  #: table bins per component used to evaluate the Gaussian profile fast


def bin_index(x: np.ndarray | float, n: int = BINS) -> np.ndarray:
    """``min(floor(n x), n - 1)`` for components in ``[0, 1]`` (clipped), as int64."""
    return np.minimum(np.floor(np.clip(np.asarray(x, float), 0.0, 1.0) * n), n - 1).astype(np.int64)


def hue_difference(h: np.ndarray | float, h_ref: float) -> np.ndarray:
    """Circular hue difference ``h - h_ref`` wrapped to ``[-0.5, 0.5)``."""
    return (np.asarray(h, float) - h_ref + 0.5) % 1.0 - 0.5


@dataclass(frozen=True)
class GaussianProfile:
    """The floor-colour profile of eq. 11-12: reference colour ``(h_r, s_r, v_r)`` and ``σ``."""

    h_r: float
    s_r: float
    v_r: float
    sigma: float

    def __post_init__(self) -> None:
        if not self.sigma > 0:
            raise ValueError("the Gaussian profile needs sigma > 0")

    def p_occ(self, hsv: np.ndarray) -> np.ndarray:
        """``pOcc`` of colours (..., 3) in [0, 1]: ``1 - dif(Δh) dif(Δs) dif(Δv)``, hue wrapped."""
        hsv = np.asarray(hsv, float)
        d2 = (
            hue_difference(hsv[..., 0], self.h_r) ** 2
            + (hsv[..., 1] - self.s_r) ** 2
            + (hsv[..., 2] - self.v_r) ** 2
        )
        return 1.0 - np.exp(-d2 / (2.0 * self.sigma**2))

    def table(self) -> np.ndarray:
        """``pOcc`` at the centres of ``GAUSS_BINS``³ bins, float32 (h, s, v)."""
        c = (np.arange(GAUSS_BINS) + 0.5) / GAUSS_BINS
        hsv = np.stack(np.meshgrid(c, c, c, indexing="ij"), -1)
        return self.p_occ(hsv).astype(np.float32)


@dataclass(frozen=True, eq=False)
class HistogramProfile:
    """The learned profile of eq. 13: counts ``f`` (free) and ``o`` (occupied), (20, 20, 20)."""

    f: np.ndarray = field(default_factory=lambda: np.zeros((BINS,) * 3, np.int64))
    o: np.ndarray = field(default_factory=lambda: np.zeros((BINS,) * 3, np.int64))

    def __post_init__(self) -> None:
        if self.f.shape != self.o.shape or self.f.ndim != 3 or len(set(self.f.shape)) != 1:
            raise ValueError("histogram profile needs f and o of the same (n, n, n) shape")

    def table(self) -> np.ndarray:
        """Eq. 13 per bin: ``o / (f + o)``, 1 where no training pixel fell; float32."""
        total = self.f + self.o
        out = np.ones(self.f.shape, np.float32)
        np.divide(self.o, total, out=out, where=total > 0, casting="unsafe")
        return out

    def p_occ(self, hsv: np.ndarray) -> np.ndarray:
        """``pOcc`` of colours (..., 3) in [0, 1] (the bin rule of the module docstring)."""
        n = self.f.shape[0]
        b = bin_index(hsv, n)
        return self.table()[b[..., 0], b[..., 1], b[..., 2]]

    def empty_bins(self) -> int:
        """Bins no training pixel fell into."""
        return int(((self.f + self.o) == 0).sum())


def accumulate(hsv8: np.ndarray, labels: np.ndarray, n: int = BINS) -> HistogramProfile:
    """Histograms ``f``, ``o`` of eq. 13 from 8-bit HSV_FULL pixels (k, 3) and labels (k,).

    ``labels``: 0 free, 1 occupied, anything else ignored.
    """
    flat = flat_bins(hsv8.reshape(-1, 3)[None], n).ravel()
    lab = labels.ravel()
    f = np.bincount(flat[lab == 0], minlength=n**3).reshape(n, n, n)
    o = np.bincount(flat[lab == 1], minlength=n**3).reshape(n, n, n)
    return HistogramProfile(f.astype(np.int64), o.astype(np.int64))


def merge(a: HistogramProfile, b: HistogramProfile) -> HistogramProfile:
    """The sum of two histogram profiles."""
    return HistogramProfile(a.f + b.f, a.o + b.o)


def _channel_luts(n: int) -> np.ndarray:
    """(256, 1, 3) int32 look-ups of 8-bit H, S, V to ``bin · n²``, ``bin · n``, ``bin``."""
    k = np.arange(256, dtype=float)
    h = bin_index(k / 256.0, n) * n * n
    s = bin_index(k / 255.0, n) * n
    v = bin_index(k / 255.0, n)
    return np.stack([h, s, v], -1).astype(np.int32).reshape(256, 1, 3)


_LUTS: dict[int, np.ndarray] = {}


def flat_bins(hsv8: np.ndarray, n: int = BINS) -> np.ndarray:
    """Flat bin index ``(h' n + s') n + v'`` of 8-bit HSV_FULL pixels (..., 3), int32."""
    lut = _LUTS.get(n)
    if lut is None:
        lut = _LUTS[n] = _channel_luts(n)
    lut = lut.reshape(256, 3)
    px = np.asarray(hsv8).reshape(-1, 3)
    flat = lut[px[:, 0], 0] + lut[px[:, 1], 1] + lut[px[:, 2], 2]
    return flat.astype(np.int32).reshape(hsv8.shape[:-1])


@dataclass(frozen=True, eq=False)
class CompiledProfile:
    """A profile's table flattened, with its per-channel look-ups: the per-image fast path."""

    table: np.ndarray  # (n³,) float32
    n: int
    luts: tuple[np.ndarray, np.ndarray, np.ndarray] = field(repr=False)


def compile_profile(profile: GaussianProfile | HistogramProfile) -> CompiledProfile:
    """Prepare a profile for :func:`occupancy_image`."""
    table = profile.table()
    n = table.shape[0]
    lut = _channel_luts(n).reshape(256, 3)
    luts = tuple(np.ascontiguousarray(lut[:, i]).astype(np.int32) for i in range(3))
    return CompiledProfile(table.ravel().astype(np.float32), n, luts)  # type: ignore[arg-type]


def occupancy_image(bgr: np.ndarray, profile: CompiledProfile) -> np.ndarray:
    """Per-pixel ``pOcc`` (rows, cols) float32 of a BGR uint8 image."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV_FULL)
    h, s, v = cv2.split(hsv)
    lh, ls, lv = profile.luts
    flat = lh[h]
    flat += ls[s]
    flat += lv[v]
    return profile.table[flat]


def hsv_unit(hsv8: np.ndarray) -> np.ndarray:
    """8-bit HSV_FULL -> components in [0, 1] (``H/256, S/255, V/255``), float64."""
    return np.asarray(hsv8, float) / (256.0, 255.0, 255.0)


def fit_gaussian(hsv8_free: np.ndarray, quantile: float = 0.95) -> GaussianProfile:
    """Eq. 11-12's reference colour and σ from floor (free) pixels (k, 3), 8-bit HSV_FULL.

    ``h_r`` is the circular mean hue, ``s_r``, ``v_r`` the medians; σ is chosen so that the
    ``quantile`` of the free pixels still has ``pOcc < 0.5`` (``D² < 2σ² ln 2``, D the colour
    distance).
    """
    hsv = hsv_unit(hsv8_free.reshape(-1, 3))
    if len(hsv) == 0:
        raise ValueError("no free pixels to fit the floor colour from")
    ang = 2 * np.pi * hsv[:, 0]
    h_r = float(np.arctan2(np.sin(ang).mean(), np.cos(ang).mean()) / (2 * np.pi)) % 1.0
    s_r, v_r = float(np.median(hsv[:, 1])), float(np.median(hsv[:, 2]))
    d = np.sqrt(
        hue_difference(hsv[:, 0], h_r) ** 2 + (hsv[:, 1] - s_r) ** 2 + (hsv[:, 2] - v_r) ** 2
    )
    sigma = max(float(np.quantile(d, quantile)) / np.sqrt(2 * np.log(2)), 1e-3)
    return GaussianProfile(h_r, s_r, v_r, sigma)
