"""exopareto importers (installed as ``exopareto.datasets``; the folder is ``datasets/``).

The import name differs from the folder so that this package never collides with the PyPI
package ``datasets``. Data flows one way: datasets → solver → store → calculator → app.

Sub-modules (imported lazily on first attribute access): ``bonab2021`` (the seed study's CSVs),
``opensim`` (``.sto``/``.mot`` files), ``smoothing`` (level shifts, periodic Fourier fit).
"""

from __future__ import annotations

import importlib

from .errors import DataError
from .trial import CONDITIONS, Trial

__all__ = ["DataError", "Trial", "CONDITIONS", "bonab2021", "grf", "opensim", "phases", "smoothing"]

_SUBMODULES = ("bonab2021", "grf", "opensim", "phases", "smoothing")


def __getattr__(name: str):
    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
