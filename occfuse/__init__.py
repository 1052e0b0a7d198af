"""occfuse: robust data fusion with occupancy grids.

Builds occupancy grids from camera, sonar and laser logs, fuses them by the methods of
Štěpán, Kulich and Přeučil, "Robust Data Fusion with Occupancy Grid", plans paths on them with a
harmonic potential field and scores each grid by the safety of its path.
"""

from __future__ import annotations

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    """``__version__``, looked up on first use (importlib.metadata is slow to import, and the
    console script must reach its interrupt handler quickly)."""
    if name != "__version__":
        raise AttributeError(f"module 'occfuse' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("occfuse")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        value = "0.0.0+unknown"
    globals()["__version__"] = value
    return value
