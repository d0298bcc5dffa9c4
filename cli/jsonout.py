"""JSON output of every ``--json`` command: strict JSON, never ``NaN`` or ``Infinity``.

Python's :func:`json.dumps` writes ``NaN``/``Infinity`` for non-finite floats, which is not JSON
(RFC 8259) and breaks other readers. :func:`dumps` turns every non-finite number (Python or NumPy)
into ``null`` and then encodes with ``allow_nan=False``, so such a value can never slip through.
"""

from __future__ import annotations

import json
import math
from pathlib import Path


def finite_or_none(obj):
    """A copy of ``obj`` with non-finite floats (and NumPy scalars/arrays) made JSON-safe."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, (str, bool, int)) or obj is None:
        return obj
    if isinstance(obj, dict):
        return {str(k) if not isinstance(k, (str, int, float, bool)) else k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [finite_or_none(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    try:
        import numpy as np

        if isinstance(obj, np.ndarray):
            return [finite_or_none(v) for v in obj.tolist()]
        if isinstance(obj, np.generic):
            return finite_or_none(obj.item())
    except ImportError:  # pragma: no cover
        pass
    return str(obj)


def dumps(obj, **kwargs) -> str:
    """``json.dumps`` of :func:`finite_or_none` (obj), strict (``allow_nan=False``)."""
    kwargs.pop("default", None)
    return json.dumps(finite_or_none(obj), allow_nan=False, **kwargs)
