"""The planner's parameters, checked on construction (pure Python, cheap to import)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from occfuse.core.planning import FREE, OCCUPIED, PATHS, SOLVERS
from occfuse.errors import UsageError


@dataclass(frozen=True)
class PlanParams:
    """Planner parameters (lengths in metres, probabilities of occupancy)."""

    robot_radius_m: float = 0.2
    safe_distance_m: float = 0.5
    occupied: float = OCCUPIED
    free: float = FREE
    unknown: Literal["obstacle", "free"] = "obstacle"
    solver: str = "exact"
    path: str = "gradient"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.robot_radius_m) and self.robot_radius_m >= 0):
            raise UsageError(f"robot radius must be >= 0 m, got {self.robot_radius_m}")
        if not (math.isfinite(self.safe_distance_m) and self.safe_distance_m >= 0):
            raise UsageError(f"safe distance must be >= 0 m, got {self.safe_distance_m}")
        if not 0.0 <= self.free <= self.occupied <= 1.0:
            raise UsageError(f"need 0 <= free {self.free} <= occupied {self.occupied} <= 1")
        if self.unknown not in ("obstacle", "free"):
            raise UsageError(f"unknown must be 'obstacle' or 'free', got {self.unknown!r}")
        if self.solver not in SOLVERS:
            raise UsageError(f"no solver {self.solver!r}", hint=f"use one of {', '.join(SOLVERS)}")
        if self.path not in PATHS:
            raise UsageError(f"no path kind {self.path!r}", hint=f"use one of {', '.join(PATHS)}")
