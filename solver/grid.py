"""Device configurations of the simulation grid (docs/solver.md#the-grid).

The reference study's grid: unassisted, and for each device (mono, bi) the ideal device plus 25
torque-limited configurations with hip and knee peak-torque limits in {70, 60, 50, 40, 30} N·m,
labelled by a capital letter for the hip (A=70 … E=30) and a lower-case letter for the knee
(a=70 … e=30): "Cb" = hip 50 N·m, knee 60 N·m. Finer or extra limits get labels "H52K38"
(hip 52 N·m, knee 38 N·m); the limit columns always carry the numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The reference study's limits (N·m), in label-letter order A..E / a..e.
STANDARD_LIMITS_NM = (70.0, 60.0, 50.0, 40.0, 30.0)
_HIP_LETTERS = "ABCDE"
_KNEE_LETTERS = "abcde"


@dataclass(frozen=True)
class Configuration:
    """One device configuration. Limits in N·m per actuator; None = unlimited (ideal)."""

    device: str                 #: 'none' | 'mono' | 'bi'
    label: str                  #: 'unassisted' | 'ideal' | 'Aa'…'Ee' | 'H52K38'
    hip_limit_nm: float | None = None
    knee_limit_nm: float | None = None


UNASSISTED = Configuration("none", "unassisted")


#: Default bound on the simulations of one build (``--max-simulations`` overrides it): the
#: 2 N·m grid (30:70:2, 885 configurations × 42 trials = 37,170) fits; the 1 N·m grid (141,330,
#: ≈ 8.5 GB store) needs the explicit override.
MAX_SIMULATIONS = 100_000
#: At most this many values in one --limits range (a sanity bound on the list itself; the grid
#: size, its square per device, is bounded by MAX_SIMULATIONS).
MAX_LIMIT_VALUES = 100_000
#: Store bytes per simulation with profiles and activations (standard grid: 131 MB / 2,226).
STORE_BYTES_PER_SIMULATION = 60_000


def label_for(hip_limit_nm: float, knee_limit_nm: float) -> str:
    """Label of a torque-limited configuration: letters on the standard grid, else 'H{hip}K{knee}'."""
    try:
        return _HIP_LETTERS[STANDARD_LIMITS_NM.index(float(hip_limit_nm))] + \
            _KNEE_LETTERS[STANDARD_LIMITS_NM.index(float(knee_limit_nm))]
    except ValueError:
        return f"H{hip_limit_nm:g}K{knee_limit_nm:g}"


def limits_for_label(label: str) -> tuple[float, float]:
    """(hip, knee) limits in N·m of a torque-limited label ('Cb' or 'H52K38')."""
    if len(label) == 2 and label[0] in _HIP_LETTERS and label[1] in _KNEE_LETTERS:
        return STANDARD_LIMITS_NM[_HIP_LETTERS.index(label[0])], STANDARD_LIMITS_NM[_KNEE_LETTERS.index(label[1])]
    if label.startswith("H") and "K" in label:
        hip, knee = label[1:].split("K", 1)
        return float(hip), float(knee)
    raise ValueError(f"label {label!r}: expected 'Aa'…'Ee' or 'H<hip>K<knee>'")


def parse_limits(spec: str) -> list[float]:
    """Parse a limit list: '30:70:2' (start:stop:step, inclusive) or '30,45,70' (N·m)."""
    spec = spec.strip()
    try:
        if ":" in spec:
            parts = [float(p) for p in spec.split(":")]
            if len(parts) != 3 or parts[2] <= 0 or parts[1] < parts[0]:
                raise ValueError
            start, stop, step = parts
            if not all(np.isfinite(parts)):
                raise ValueError
            count = math.floor((stop - start) / step + 1e-6) + 1
            if count > MAX_LIMIT_VALUES:
                raise ValueError(f"--limits {spec!r}: {count:,} values; at most {MAX_LIMIT_VALUES:,} "
                                 f"(every hip × knee pair is solved: {count:,}² pairs per device)")
            values = np.arange(start, stop + step * 1e-6, step)
            out = [float(round(v, 6)) for v in values]
        else:
            out = [float(p) for p in spec.split(",") if p.strip()]
    except ValueError as exc:
        if str(exc).startswith("--limits"):
            raise
        raise ValueError(f"--limits {spec!r}: expected 'start:stop:step' or a comma list of N·m values") from None
    if not out or any(v <= 0 or not np.isfinite(v) for v in out):
        raise ValueError(f"--limits {spec!r}: limits must be positive N·m values")
    return sorted(set(out), reverse=True)


def device_configurations(device: str, limits_nm=STANDARD_LIMITS_NM, *, ideal: bool = True) -> list[Configuration]:
    """Ideal + every (hip, knee) pair of limits for one device, hip outer (high→low), knee inner."""
    if device not in ("mono", "bi"):
        raise ValueError(f"device {device!r}: expected 'mono' or 'bi'")
    out = [Configuration(device, "ideal")] if ideal else []
    for h in sorted(limits_nm, reverse=True):
        for k in sorted(limits_nm, reverse=True):
            out.append(Configuration(device, label_for(h, k), float(h), float(k)))
    return out


def grid_size(extra_limits_nm=None) -> int:
    """Configurations per trial of :func:`standard_grid` (computed without building it)."""
    n = len(set(STANDARD_LIMITS_NM) | {float(v) for v in (extra_limits_nm or ())})
    return 1 + 2 * (1 + n * n)


def check_grid_size(extra_limits_nm, n_trials: int, max_simulations: int = MAX_SIMULATIONS) -> int:
    """Refuse (ValueError) a grid above ``max_simulations`` simulations, before any work starts.

    Returns the number of simulations. The message gives the size, the estimated store size
    (≈ 60 kB per simulation with profiles and muscle activations, measured on the standard
    grid: 131 MB for 2,226) and the flag that overrides the limit.
    """
    per_trial = grid_size(extra_limits_nm)
    total = per_trial * int(n_trials)
    if total > max_simulations:
        raise ValueError(f"--limits: the grid has {per_trial:,} configurations per trial × {n_trials} trials = "
                         f"{total:,} simulations (store ≈ {total * STORE_BYTES_PER_SIMULATION / 1e9:.1f} GB), "
                         f"above the limit of {max_simulations:,}; use a coarser --limits step, or allow it "
                         f"with --max-simulations {total}")
    return total


def standard_grid(extra_limits_nm=None) -> list[Configuration]:
    """The reference study's 53 configurations per trial, plus every pair from ``extra_limits_nm``."""
    limits = list(STANDARD_LIMITS_NM)
    if extra_limits_nm:
        limits = sorted(set(limits) | {float(v) for v in extra_limits_nm}, reverse=True)
    out = [UNASSISTED]
    for dev in ("mono", "bi"):
        out += device_configurations(dev, limits)
    return out


def configuration(device: str, hip: str | float | None = None, knee: str | float | None = None) -> Configuration:
    """A configuration from CLI-style values: device 'none', or hip/knee limits in N·m or 'ideal'."""
    if device == "none":
        return UNASSISTED
    if device not in ("mono", "bi"):
        raise ValueError(f"--device {device!r}: expected none, mono or bi")
    def _lim(v, name):
        if v is None or str(v).lower() in ("ideal", "none", "inf"):
            return None
        try:
            f = float(v)
        except ValueError:
            raise ValueError(f"--{name} {v!r}: expected a torque limit in N·m or 'ideal'") from None
        if not (f > 0 and np.isfinite(f)):
            raise ValueError(f"--{name} {v!r}: a torque limit must be a positive number of N·m")
        return f
    h, k = _lim(hip, "hip"), _lim(knee, "knee")
    if h is None and k is None:
        return Configuration(device, "ideal")
    if h is None or k is None:
        raise ValueError("--hip and --knee: give both limits, or 'ideal' for both")
    return Configuration(device, label_for(h, k), h, k)
