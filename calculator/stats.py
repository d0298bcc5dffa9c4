"""Statistics over trials (docs/calculator.md#statistics: mean ± SD over the 21 trials).

Arrays are (configurations, trials); NaN marks a missing value (not run, or not in the source)
and is left out; a row with no value gives NaN. SD is the sample SD (ddof = 1); with fewer than two
values it is NaN.
"""

from __future__ import annotations

import numpy as np


def count_finite(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Number of non-NaN values along ``axis``."""
    return np.sum(np.isfinite(x), axis=axis)


def nanmean(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Mean over non-NaN values (NaN where there are none), without warnings."""
    x = np.asarray(x, float)
    n = count_finite(x, axis)
    s = np.nansum(x, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)


def nansd(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """Sample standard deviation (ddof = 1) over non-NaN values; NaN with < 2 values."""
    x = np.asarray(x, float)
    n = count_finite(x, axis)
    m = nanmean(x, axis)
    d = np.where(np.isfinite(x), x - np.expand_dims(m, axis), 0.0)
    ss = np.sum(d * d, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1, np.sqrt(ss / np.maximum(n - 1, 1)), np.nan)


def subject_means(values: np.ndarray, subject_ids) -> tuple[list[str], np.ndarray]:
    """Per-subject means over trials (last axis) for tests needing independent samples."""
    subject_ids = np.asarray(subject_ids)
    subjects = sorted(set(subject_ids.tolist()))
    out = np.stack([nanmean(values[..., subject_ids == s], axis=-1) for s in subjects], axis=-1)
    return subjects, out


def paired_t_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Paired t-test of per-subject means (1-D) on a − b; returns (t, two-sided p)."""
    from scipy import stats as _st

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 2:
        return float("nan"), float("nan")
    res = _st.ttest_rel(a[ok], b[ok])
    return float(res.statistic), float(res.pvalue)
