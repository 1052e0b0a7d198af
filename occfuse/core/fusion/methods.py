"""The fusion methods of the paper's Table I (and occfuse's own): the one table.

A *method* says which source grids to build from a log and which grid-level rule of
:mod:`occfuse.core.fusion.rules` combines them. :data:`METHODS` is the one table: its keys are
the CLI's ``--method`` choices and the config's ``fusion.method`` values. Pure Python, light to
import (the CLI reads the table at start-up).

=========================  =====================================  ===========================
method                     source grids (from a log)              combined by
=========================  =====================================  ===========================
``one-grid``               one grid of all sensors (III-A)        nothing: it is the result
``one-grid-filtered``      the same, sonar filtered by the laser  nothing
``two-grid``               one grid per sensor                    eq. 18-19 (III-B)
``two-grid-acc``           one grid per sensor                    eq. 20-21 (III-C)
``two-grid-filtered``      per sensor, sonar filtered by laser    eq. 18-19
``two-grid-filtered-acc``  per sensor, sonar filtered by laser    eq. 20-21
``occfuse-evidence``       per sensor, sonar filtered by laser    evidence-aware rule
                           (when the laser is one of them)
=========================  =====================================  ===========================

Per-sensor grids are ordered from the least to the most accurate sensor, :data:`ACCURACY_ORDER`
(sonar, camera, laser), which is the order the -acc and evidence rules need; ``two-grid`` does
not depend on it. With grid files instead of a log, the files are used in the order given (GRID1
the least accurate); the ``*-filtered`` methods then check that the sonar grid was built with
filtration, and the ``one-grid`` methods need the log.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from occfuse.core.fusion.params import (
    DEFAULT_ACC,
    DEFAULT_EVIDENCE_THRESHOLD,
    DEFAULT_THRESHOLD,
    check_acc,
    check_threshold,
)
from occfuse.errors import UsageError

ACCURACY_ORDER = ("sonar", "camera", "laser")
"""The sensors from the least to the most accurate: the order of per-sensor source grids."""


@dataclass(frozen=True)
class FusionMethod:
    """One row of Table I: what to build from a log and how to combine it.

    Parameters
    ----------
    name
        The method's name (CLI, config, docs, provenance).
    rule
        The :data:`~occfuse.core.fusion.FUSION_RULES` entry combining the per-sensor grids, or
        ``None``: all sensors go into one grid, which is the result.
    filter_sonar
        Build the sonar's grid with laser filtration: ``True``, ``False``, or ``None`` for "when
        the laser is one of the sensors".
    params
        The rule parameters the method uses (recorded in the output's provenance).
    summary
        One line for ``--help`` and the docs.
    """

    name: str
    rule: str | None
    filter_sonar: bool | None
    params: tuple[str, ...]
    summary: str

    def filters(self, sensors: Sequence[str]) -> bool:
        """Whether the sonar is filtered by the laser for these sensors."""
        if self.filter_sonar is None:
            return "sonar" in sensors and "laser" in sensors
        return self.filter_sonar


def _method(name: str, rule: str | None, filter_sonar: bool | None, summary: str) -> FusionMethod:
    params = {
        None: (),
        "two-grid": ("threshold",),
        "two-grid-acc": ("threshold", "acc"),
        "occfuse-evidence": ("threshold", "acc", "evidence_threshold"),
    }[rule]
    return FusionMethod(name, rule, filter_sonar, params, summary)


METHODS: dict[str, FusionMethod] = {
    m.name: m
    for m in (
        _method("one-grid", None, False, "all sensors into one grid (III-A)"),
        _method("one-grid-filtered", None, True, "one grid, sonar filtered by the laser (III-A)"),
        _method("two-grid", "two-grid", False, "a grid per sensor; eq. 18, Bayes eq. 19 (III-B)"),
        _method(
            "two-grid-acc",
            "two-grid-acc",
            False,
            "a grid per sensor; different accuracy, eq. 20-21 (III-C)",
        ),
        _method("two-grid-filtered", "two-grid", True, "two-grid, sonar filtered by the laser"),
        _method(
            "two-grid-filtered-acc",
            "two-grid-acc",
            True,
            "two-grid-acc, sonar filtered by the laser",
        ),
        _method(
            "occfuse-evidence",
            "occfuse-evidence",
            None,
            "ours: each sensor clears only what it can see",
        ),
    )
}
"""Fusion methods by name; the keys are the CLI's and the config's choices."""


@dataclass(frozen=True)
class FusionSection:
    """The config file's ``fusion`` section; command-line options override it."""

    method: str | None = None
    threshold: float = DEFAULT_THRESHOLD
    acc: int = DEFAULT_ACC
    evidence_threshold: float = DEFAULT_EVIDENCE_THRESHOLD

    def __post_init__(self) -> None:
        if self.method is not None and self.method not in METHODS:
            raise ValueError(f"method {self.method!r} is not one of {', '.join(METHODS)}")
        for name in ("threshold", "evidence_threshold"):
            if not 0.5 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in (0.5, 1]")
        if self.acc < 0:
            raise ValueError("acc must be >= 0 (cells)")


# --- choosing ---------------------------------------------------------------------------------


def get_method(name: str | None) -> FusionMethod:
    """The method called ``name``, or a :class:`UsageError` listing the known ones."""
    if name is None:
        raise UsageError(
            "no fusion method given",
            hint=f"pass --method (or fusion.method in the config): {', '.join(METHODS)}",
        )
    try:
        return METHODS[name]
    except KeyError:
        raise UsageError(
            f"unknown fusion method {name!r}", hint=f"use one of {', '.join(METHODS)}"
        ) from None


def rule_params(method: FusionMethod, section: FusionSection) -> dict[str, Any]:
    """The parameters ``method`` uses, from ``section``, checked."""
    check_threshold(section.threshold)
    check_threshold(section.evidence_threshold)
    check_acc(section.acc)
    return {name: getattr(section, name) for name in method.params}


def parse_sensors(text: str | Sequence[str]) -> tuple[str, ...]:
    """``"sonar,laser"`` (or a list) as sensors sorted by :data:`ACCURACY_ORDER`.

    Raises
    ------
    UsageError
        An unknown or repeated sensor, or fewer than two.
    """
    items = text.split(",") if isinstance(text, str) else list(text)
    names = [s.strip().lower() for s in items if s.strip()]
    unknown = [s for s in names if s not in ACCURACY_ORDER]
    if unknown:
        raise UsageError(
            f"unknown sensor {unknown[0]!r}",
            hint=f"use a comma-separated list of {', '.join(ACCURACY_ORDER)}",
        )
    if len(set(names)) != len(names):
        raise UsageError(f"a sensor is named twice in {','.join(names)}")
    if len(names) < 2:
        raise UsageError(
            f"fusion needs at least two sensors, got {','.join(names) or 'none'}",
            hint="for one sensor use occfuse build-grid",
        )
    return tuple(s for s in ACCURACY_ORDER if s in names)


@dataclass(frozen=True)
class Source:
    """One grid to build from a log: these sensors in one grid, the sonar filtered or not."""

    sensors: tuple[str, ...]
    filter_sonar: bool

    @property
    def name(self) -> str:
        """``laser``, ``sonar-filtered``, ``sonar+laser``, …: the layer's name."""
        return "+".join(self.sensors) + ("-filtered" if self.filter_sonar else "")


def sources_for(method: FusionMethod, sensors: Sequence[str]) -> list[Source]:
    """The grids ``method`` builds from a log with ``sensors``, least accurate first.

    Raises
    ------
    UsageError
        Filtration without both sonar and laser.
    """
    sensors = parse_sensors(sensors)
    filt = method.filters(sensors)
    if filt and not ("sonar" in sensors and "laser" in sensors):
        raise UsageError(
            f"method {method.name} filters the sonar by the laser, which needs "
            f"both; got --sensors {','.join(sensors)}",
            hint="add sonar and laser to --sensors, or use the unfiltered method",
        )
    if method.rule is None:
        return [Source(sensors, filt)]
    return [Source((s,), filt and s == "sonar") for s in sensors]
