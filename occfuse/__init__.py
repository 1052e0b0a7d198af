"""occfuse: robust data fusion with occupancy grids.

Builds occupancy grids from camera, sonar and laser logs, fuses them by the methods of
Štěpán, Kulich and Přeučil, "Robust Data Fusion with Occupancy Grid", plans paths on them with a
harmonic potential field and scores each grid by the safety of its path.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("occfuse")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
