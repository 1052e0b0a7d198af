"""occfuse: robust data fusion with occupancy grids.

Builds occupancy grids from camera, sonar and laser logs, fuses them by the methods of
Štěpán, Kulich and Přeučil, "Robust Data Fusion with Occupancy Grid", plans paths on them with a
harmonic potential field and scores each grid by the safety of its path.
"""

from __future__ import annotations

__all__ = ["__version__"]

__version__ = "0.1.0"
"""The release; pyproject.toml reads it from here (one place), so that no command has to import
importlib.metadata (slow to import, and 3 MB of memory) to stamp its outputs."""
