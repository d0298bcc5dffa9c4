"""Device configurations of the simulation grid (docs/solver.md#the-grid).

The reference study's grid: unassisted, and for each device (mono, bi) the ideal device plus 25
torque-limited configurations with hip and knee peak-torque limits in {70, 60, 50, 40, 30} N·m,
labelled by a capital letter for the hip (A=70 … E=30) and a lower-case letter for the knee
(a=70 … e=30): "Cb" = hip 50 N·m, knee 60 N·m. Finer or extra limits get labels "H52K38"
(hip 52 N·m, knee 38 N·m); the limit columns always carry the numbers.
"""

from __future__ import annotations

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
            values = np.arange(start, stop + step * 1e-6, step)
            out = [float(round(v, 6)) for v in values]
        else:
            out = [float(p) for p in spec.split(",") if p.strip()]
    except ValueError:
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
