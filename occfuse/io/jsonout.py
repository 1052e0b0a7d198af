"""JSON as strict parsers read it: NaN and infinities become ``null``.

Python's ``json`` writes ``NaN`` and ``Infinity``, which are not JSON: ``jq``, JavaScript's
``JSON.parse`` and most other readers refuse them. occfuse has such values where a number does
not exist (no path: no safety; a pattern without obstacles: no finite clearance), so every JSON
it prints or writes goes through :func:`dumps`. Numpy scalars and arrays become plain numbers and
lists; anything else unknown becomes its ``str``.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` with non-finite floats as ``None`` and numpy values as Python ones."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`plain` ``(value)``: strict JSON (``allow_nan=False``)."""
    return json.dumps(plain(value), allow_nan=False, default=str, **kwargs)
