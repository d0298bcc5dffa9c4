"""Dominance and Pareto fronts (docs/calculator.md#formulas, "Dominance").

A configuration is dominated if another configuration of the same group (device × condition, or
all devices of a condition for the cross-device front) has both a strictly higher mean metabolic
reduction and a strictly lower mean power consumption. Configurations with a missing (NaN)
objective, or excluded by ``mask`` (the ideal devices: unbounded references), are not on any front
and do not dominate; their result is ``None``.
"""

from __future__ import annotations

import numpy as np


def dominated_pairwise(reduction: np.ndarray, power: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """The definition, point by point (O(n²) time and memory; the reference :func:`dominated` is
    checked against): boolean (n,), True where some other eligible point has a strictly higher
    reduction and a strictly lower power."""
    r = np.where(eligible, reduction, np.nan)
    p = np.where(eligible, power, np.nan)
    better = (r[None, :] > r[:, None]) & (p[None, :] < p[:, None])  # [i, j]: j dominates i
    return better.any(axis=1)


def dominated(reduction: np.ndarray, power: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """Boolean (n,): True where some other eligible point has a strictly higher reduction and a
    strictly lower power; False for ineligible or NaN points (they neither dominate nor are
    dominated). The same result as :func:`dominated_pairwise`, by one sort (O(n log n)): sorted
    by power, a point is dominated iff the highest reduction among the points of strictly lower
    power exceeds its own (the fine 1 N·m grid has 3,364 configurations per condition: the
    pairwise matrices were 11 million entries per front)."""
    r = np.where(eligible, np.asarray(reduction, float), np.nan)
    p = np.where(eligible, np.asarray(power, float), np.nan)
    out = np.zeros(r.shape[0], bool)
    idx = np.flatnonzero(np.isfinite(r) & np.isfinite(p))
    if idx.size < 2:
        return out
    order = np.argsort(p[idx], kind="stable")
    ps, rs = p[idx][order], r[idx][order]
    best = np.maximum.accumulate(rs)                      # highest reduction up to each position
    first = np.searchsorted(ps, ps, side="left")          # first position of the same power
    best_lower = np.where(first > 0, best[np.maximum(first - 1, 0)], -np.inf)   # strictly lower power
    out[idx[order]] = best_lower > rs
    return out


def front_membership(reduction, power, groups, eligible) -> list:
    """Per point: True (non-dominated in its group), False (dominated) or None (not eligible)."""
    reduction = np.asarray(reduction, float)
    power = np.asarray(power, float)
    groups = np.asarray(groups)
    ok = np.asarray(eligible, bool) & np.isfinite(reduction) & np.isfinite(power)
    out = np.full(reduction.shape[0], None, dtype=object)
    for g in np.unique(groups):
        sel = groups == g
        idx = np.flatnonzero(sel & ok)
        dom = dominated(reduction[idx], power[idx], np.ones(idx.size, bool))
        out[idx] = ~dom
    return out.tolist()
