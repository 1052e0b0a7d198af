"""The fusion rules' parameters: defaults and their checks (pure Python, light to import)."""

from __future__ import annotations

from occfuse.errors import UsageError

DEFAULT_THRESHOLD = 0.75
"""``T_Occ`` of eq. 18, 20-21 when none is given (the paper does not print its value).

No single reading of the default sensor models exceeds it (the sonar's ``p_occ`` is 0.7, the
laser's 0.75), two agreeing ones do (two sonar hits give 0.84), and the 0.98 clamp a repeatedly
seen obstacle reaches is far above it. On the sample logs every T in [0.6, 0.75] gives the
paper's doorway result (two grids close the door, two grids with filtration open it); at 0.8 a
15 cm gap, too narrow for the robot, stays open in the door, at 0.9 a 40 cm one.
"""

DEFAULT_EVIDENCE_THRESHOLD = 0.9
"""``T_s`` of :func:`occfuse_evidence`: how sure the wide-beam sensor must be of an obstacle no
precise sensor sees. 0.9 is about three sonar hits more than misses on the cell (the sonar
model's ``p_occ`` is 0.7), below the 0.98 clamp that a low box seen from many poses reaches. On
the sample logs 0.85-0.97 all keep both low boxes; higher values trade box cover for fewer
phantom sonar arcs.
"""

DEFAULT_ACC = 2
"""``acc`` of eq. 20 in cells when none is given: a 5 x 5 window, ±0.10 m at 5 cm cells.

The sonar's range error is ``max(5 cm, 2 % of the range)``, 5-10 cm within the 5 m the sample
rooms span; its angular error is absorbed by the Bayes update of many readings, not by ``acc``.
On the sample logs acc = 1, 2 or 4 changes no door, box or path result.
"""


def check_threshold(threshold: float) -> float:
    """``threshold`` if it lies in (0.5, 1], else a :class:`UsageError`.

    ``T = 0.5`` would divide by zero in eq. 18; ``T = 1`` disables the first rule (only cells
    at exactly 1 are occupied) and leaves the stretch of ``[0.5, 1]`` the identity.
    """
    t = float(threshold)
    if not 0.5 < t <= 1.0:
        raise UsageError(
            f"fusion threshold must lie in (0.5, 1], got {threshold}",
            hint="the paper's T_Occ is an occupancy probability above 0.5",
        )
    return t


def check_acc(acc: int) -> int:
    """``acc`` if it is a whole number of cells >= 0, else a :class:`UsageError`."""
    if isinstance(acc, bool) or int(acc) != acc or acc < 0:
        raise UsageError(f"fusion acc must be a whole number of cells >= 0, got {acc}")
    return int(acc)
