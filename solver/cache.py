"""Start-up caches under the user cache directory (docs/solver.md, "Start-up").

Two things every ``solver run`` needs are slow to derive and never change between runs unless
their inputs do:

- the compiled MyoLeg model (``<root>/models``, :func:`exopareto.solver.model.load_myolegs`);
- the GRF template (``<root>/grf``, :func:`grf_template`): OpenSim's measured walking GRF
  normalised by body weight and stance time (:func:`exopareto.datasets.grf.grf_template`), whose
  ``.mot`` is ~50 ms to parse and validate.

``<root>`` is ``$EXOPARETO_CACHE_DIR``, else the user cache directory (platformdirs:
``$XDG_CACHE_HOME/exopareto`` or ``~/.cache/exopareto`` on Linux). A cached value is keyed by the
*content* (SHA-256) of every input file and of the code that derives it, so shared data corrected
between sessions (or an edited importer) is picked up on the next run; a missing, stale or damaged
cache file is recomputed and rewritten (atomically: temporary name + rename). ``EXOPARETO_CACHE=0``
switches these caches off (always recompute, never write).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

#: Version of the GRF-template cache layout; bump when what is cached (or how) changes.
GRF_CACHE_FORMAT = 1


def cache_root() -> Path:
    """``$EXOPARETO_CACHE_DIR``, else the user cache directory of exopareto (platformdirs)."""
    env = os.environ.get("EXOPARETO_CACHE_DIR")
    if env:
        return Path(env)
    try:
        from platformdirs import user_cache_dir

        return Path(user_cache_dir("exopareto", appauthor=False))
    except ImportError:  # pragma: no cover - platformdirs is a dependency
        return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "exopareto"


def caches_enabled() -> bool:
    """False when ``$EXOPARETO_CACHE`` is 0/false/no/off."""
    return os.environ.get("EXOPARETO_CACHE", "1").strip().lower() not in ("0", "false", "no", "off")


def _write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file and a rename; a read-only or full cache
    folder only costs the recomputation next time."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError:
        pass


def grf_template_key(xml_path: str | os.PathLike, side: str, threshold_n: float) -> str | None:
    """SHA-256 over everything :func:`exopareto.datasets.grf.grf_template` depends on: the
    ExternalLoads ``.xml`` bytes, the bytes of every data file it names, the path as given (it is
    in the template's ``source``), ``side``, ``threshold_n``, the template sampling, the source of
    the importer modules (``datasets/grf.py``, ``datasets/opensim.py``) and
    :data:`GRF_CACHE_FORMAT`. None when an input is missing or unreadable (the caller then
    derives the template, which raises the importer's own error)."""
    from exopareto.datasets import errors as errors_mod
    from exopareto.datasets import grf as grf_mod
    from exopareto.datasets import opensim as opensim_mod

    h = hashlib.sha256()
    h.update(json.dumps([GRF_CACHE_FORMAT, str(xml_path), side, float(threshold_n),
                         grf_mod.TEMPLATE_SAMPLES]).encode())
    try:
        for module in (grf_mod, opensim_mod, errors_mod):
            h.update(b"\0code\0" + Path(module.__file__).read_bytes())
        h.update(b"\0xml\0" + Path(xml_path).read_bytes())
        data_files = dict.fromkeys(str(f.data_file) for f in grf_mod.read_external_loads(xml_path))
        for f in data_files:
            h.update(b"\0data\0" + f.encode() + b"\0" + Path(f).read_bytes())
    except (OSError, ValueError):   # DataError is a ValueError: let grf_template report it
        return None
    return h.hexdigest()


def grf_template_cache_path(xml_path: str | os.PathLike) -> Path:
    """The cache file of the template of ``xml_path`` (one file per path; its content key inside)."""
    name = hashlib.sha256(str(xml_path).encode()).hexdigest()[:24]
    return cache_root() / "grf" / f"template-{name}.json"


def grf_template(xml_path: str | os.PathLike, side: str = "r", threshold_n: float | None = None):
    """:func:`exopareto.datasets.grf.grf_template` of ``xml_path``, from the cache when its inputs
    are unchanged (bit-identical: floats are stored as their shortest round-tripping repr)."""
    from exopareto.datasets import grf as grf_mod

    if threshold_n is None:
        threshold_n = grf_mod.CONTACT_THRESHOLD_N
    key = grf_template_key(xml_path, side, threshold_n) if caches_enabled() else None
    if key is None:
        return grf_mod.grf_template(xml_path, side=side, threshold_n=threshold_n)
    path = grf_template_cache_path(xml_path)
    names = [f.name for f in dataclasses.fields(grf_mod.GrfTemplate)]
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
        if d.get("key") == key and sorted(d["fields"]) == sorted(names):
            values = {k: np.array(v["array"], dtype=v["dtype"]) if isinstance(v, dict) else v
                      for k, v in d["fields"].items()}
            tpl = grf_mod.GrfTemplate(**values)
            if tpl.s.shape == (grf_mod.TEMPLATE_SAMPLES,) and tpl.grf_bw.shape == (grf_mod.TEMPLATE_SAMPLES, 3):
                return tpl
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass   # missing, stale or damaged: derived and rewritten below
    tpl = grf_mod.grf_template(xml_path, side=side, threshold_n=threshold_n)
    fields = {}
    for k in names:
        v = getattr(tpl, k)
        fields[k] = {"array": v.tolist(), "dtype": v.dtype.str} if isinstance(v, np.ndarray) else v
    _write_atomic(path, json.dumps({"key": key, "fields": fields}))
    return tpl
