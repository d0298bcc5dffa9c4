"""Dominance and Pareto fronts (docs/calculator.md#formulas, "Dominance").

A configuration is dominated if another configuration of the same group (device × condition, or
all devices of a condition for the cross-device front) has both a strictly higher mean metabolic
reduction and a strictly lower mean power consumption. Configurations with a missing (NaN)
objective, or excluded by ``mask`` (the ideal devices: unbounded references), are not on any front
and do not dominate; their result is ``None``.
"""

from __future__ import annotations

import numpy as np


def dominated(reduction: np.ndarray, power: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """Boolean (n,): True where some other eligible point has higher reduction and lower power."""
    r = np.where(eligible, reduction, np.nan)
    p = np.where(eligible, power, np.nan)
    better = (r[None, :] > r[:, None]) & (p[None, :] < p[:, None])  # [i, j]: j dominates i
    return better.any(axis=1)


def front_membership(reduction, power, groups, eligible) -> list:
    """Per point: True (non-dominated in its group), False (dominated) or None (not eligible)."""
    reduction = np.asarray(reduction, float)
    power = np.asarray(power, float)
    groups = np.asarray(groups)
    ok = np.asarray(eligible, bool) & np.isfinite(reduction) & np.isfinite(power)
    out: list = [None] * reduction.shape[0]
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        dom = dominated(reduction[idx], power[idx], ok[idx])
        for k, i in enumerate(idx):
            if ok[i]:
                out[i] = not bool(dom[k])
    return out
