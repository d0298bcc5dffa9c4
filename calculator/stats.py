"""Statistics over trials and subjects (docs/calculator.md, "Statistics").

Descriptive (the calculator's columns): arrays are (configurations, trials); NaN marks a missing
value (not run, or not in the source) and is left out; a row with no value gives NaN. SD is the
sample SD (ddof = 1); with fewer than two values it is NaN.

Inferential (the study's tests: repeated-measures ANOVA with subjects random, Tukey post-hoc
comparisons, p < 0.05): :func:`rm_anova`, :func:`tukey_rm`, :func:`paired_test`, and the
nested/mixed alternative :func:`rm_anova_mixed`. Inputs are per-trial values with a subject id
and one column per within-subject factor.

How trials enter. Each subject walked 3 trials per condition, and in the study's data the trials
of one condition are not the trials of the other (only the subjects are paired across
conditions), so the independent unit is the subject. :func:`rm_anova` therefore averages each
subject's trials per cell first (default ``method = 'subject_means'``, the classical univariate
repeated-measures ANOVA, Winer 1971): for balanced data its F equals the F of the mixed model
with subjects random, subject × factor random and trials as replicates (the error term of a
within-subject effect is its interaction with subjects, not the trial-to-trial scatter) — the
test ``test_rm_anova_both_methods_match_hand_computation`` shows both on synthetic balanced data.
With missing trials (the reference grid has 10 never-run simulations, all of one subject's one
trial) the subject mean of the remaining trials is used; a subject lacking a whole cell is left
out of that analysis (listwise) and named in ``dropped``. The mixed model
(:func:`rm_anova_mixed`, statsmodels ``MixedLM``, REML) uses every trial and gives the same F on
balanced data; it is slower (an iterative fit, ~0.1–1 s) and its denominator degrees of freedom
are only approximate in unbalanced data, so it is the cross-check, not the default.

Library: statsmodels (``AnovaRM`` for the F tests, ``MixedLM`` for the mixed model) and scipy
(F, χ² and studentised-range distributions). statsmodels rather than pingouin: it is the
long-maintained reference implementation (numpy, scipy, pandas, patsy; no plotting or machine
learning dependencies, which pingouin pulls in through seaborn and scikit-learn) and it has
both the univariate rm-ANOVA and the linear mixed model we need to justify the averaging.
statsmodels gives neither Mauchly's test nor the Greenhouse–Geisser ε, so they are computed here
from the covariance of orthonormal contrasts (formulas below; only the χ² and F distributions
come from scipy), and the F of those contrasts is checked against ``AnovaRM`` in the tests.

Formulas (orthonormal contrasts, n subjects, effect E with p = Π(k_f − 1) degrees of freedom):
each subject's vector y of cell means (factors in order, the first slowest) is projected on
M_E = ⊗_f (C_f if f ∈ E else 1ᵀ/√k_f), C_f the (k_f − 1) × k_f orthonormal contrasts; z = M_E·y;
SS_E = n·|z̄|², SS_E×S = Σ_i |z_i − z̄|², F = (SS_E/p)/(SS_E×S/(p(n − 1))); partial
η² = SS_E/(SS_E + SS_E×S). S = cov(z) (p × p); Greenhouse–Geisser ε = tr(S)²/(p·tr(S²))
(Greenhouse & Geisser 1959), corrected p from F(ε·p, ε·p(n − 1)); Mauchly's W = det S/(tr S/p)^p,
χ² = −(n − 1 − (2p² + p + 2)/(6p))·ln W with p(p + 1)/2 − 1 degrees of freedom (Mauchly 1940);
both need n − 1 ≥ p (else NaN, "n too small").

Tukey HSD for repeated measures (Maxwell & Delaney 2004, ch. 11): over the k cells of the
compared factor(s) (per-subject means, other factors averaged), MSE = the one-way
SS_cells×S/((k − 1)(n − 1)), q = |ȳ_b − ȳ_a|/√(MSE/n), p = P(Q_{k,(k−1)(n−1)} > q) (scipy's
studentised range). With k = 2 it is the paired t-test (q = √2·|t|). Effect size per pair:
Cohen's d_z = mean/SD of the paired per-subject differences.

Guards (docs/calculator.md): fewer than :data:`MIN_SUBJECTS` subjects with every cell → "n too
small"; an error sum of squares that is zero to rounding (relative to the data's scale, tolerance
:data:`REL_TOL`) → "no variance" — then no p is reported (NaN), never a meaningless p ≈ 0.

References
----------
Winer BJ (1971) Statistical Principles in Experimental Design, 2nd ed., McGraw-Hill.
Greenhouse SW, Geisser S (1959) "On methods in the analysis of profile data", Psychometrika 24:95–112.
Mauchly JW (1940) "Significance test for sphericity of a normal n-variate distribution", Ann Math
Stat 11:204–209.
Maxwell SE, Delaney HD (2004) Designing Experiments and Analyzing Data, 2nd ed., Erlbaum.
Seabold S, Perktold J (2010) "statsmodels: Econometric and statistical modeling with Python",
Proc. 9th Python in Science Conf.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

#: Significance level of the study (p < 0.05).
ALPHA = 0.05
#: Fewer subjects with every cell than this: no test ("n too small"). Three subjects give a
#: paired test 2 degrees of freedom; with 2 (1 degree of freedom) a p value means little.
MIN_SUBJECTS = 3
#: An error SS below (REL_TOL · scale)² · n (scale: the largest |cell mean|, at least 1e-12) is zero.
REL_TOL = 1e-9
N_TOO_SMALL = "n too small"
NO_VARIANCE = "no variance"


# ------------------------------------------------------------------------------------------
# descriptive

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


# ------------------------------------------------------------------------------------------
# inputs: per-trial values → per-subject cell means

@dataclass(frozen=True)
class CellMeans:
    """Per-subject means of every cell of a within-subject design.

    ``y`` is (subjects, cells), cells in C order over ``levels`` (the first factor slowest);
    only subjects with every cell are kept (``dropped``: the others)."""

    factors: tuple[str, ...]
    levels: tuple[tuple[str, ...], ...]      #: levels of each factor, in order
    subjects: tuple[str, ...]
    y: np.ndarray
    dropped: tuple[str, ...] = ()

    @property
    def cells(self) -> list[tuple[str, ...]]:
        return list(itertools.product(*self.levels))

    @property
    def n(self) -> int:
        return int(self.y.shape[0])


def cell_means(subject, values, factor_values: dict[str, list], levels: dict[str, list] | None = None) -> CellMeans:
    """Average per-trial ``values`` per subject and cell.

    ``subject``: (m,) subject ids; ``values``: (m,) floats (NaN = missing, left out);
    ``factor_values``: factor name → (m,) level of each observation; ``levels``: optional order
    of the levels (default: first appearance). ``ValueError`` naming the factor when a factor
    has fewer than two levels."""
    subject = np.asarray(subject).astype(str)
    values = np.asarray(values, float)
    names = tuple(factor_values)
    lv = []
    for f in names:
        col = np.asarray(factor_values[f]).astype(str)
        order = [str(x) for x in (levels or {}).get(f, [])] or list(dict.fromkeys(col.tolist()))
        if len(order) < 2:
            raise ValueError(f"factor {f!r}: needs at least two levels, has {order}")
        lv.append(tuple(order))
    cells = list(itertools.product(*lv))
    cindex = {c: i for i, c in enumerate(cells)}
    keys = list(zip(*[np.asarray(factor_values[f]).astype(str) for f in names]))
    subjects = sorted(set(subject.tolist()))
    sindex = {s: i for i, s in enumerate(subjects)}
    tot = np.zeros((len(subjects), len(cells)))
    cnt = np.zeros((len(subjects), len(cells)))
    for s, k, v in zip(subject, keys, values):
        if k in cindex and math.isfinite(v):
            tot[sindex[s], cindex[k]] += v
            cnt[sindex[s], cindex[k]] += 1
    complete = (cnt > 0).all(axis=1)
    y = tot[complete] / cnt[complete]
    return CellMeans(names, tuple(lv), tuple(s for s, c in zip(subjects, complete) if c), y,
                     tuple(s for s, c in zip(subjects, complete) if not c))


# ------------------------------------------------------------------------------------------
# repeated-measures ANOVA

@dataclass(frozen=True)
class Sphericity:
    """Mauchly's test and the Greenhouse–Geisser ε of one effect (NaN where not defined)."""

    mauchly_w: float
    chi2: float
    dof: float
    p: float
    epsilon_gg: float


@dataclass(frozen=True)
class Effect:
    """One effect of a repeated-measures ANOVA (F test against its interaction with subjects)."""

    effect: str                 #: factor names joined by ':'
    df_num: float
    df_den: float
    F: float
    p: float                    #: uncorrected p
    p_gg: float                 #: Greenhouse–Geisser corrected p (= p for 1-df effects)
    partial_eta_sq: float       #: SS_E/(SS_E + SS_E×S)
    sphericity: Sphericity
    message: str = ""           #: '' or why no p ("n too small", "no variance")

    @property
    def significant(self) -> bool | None:
        return None if not math.isfinite(self.p) else bool(self.p < ALPHA)

    def to_dict(self) -> dict:
        s = self.sphericity
        return {"effect": self.effect, "df_num": self.df_num, "df_den": self.df_den, "F": self.F,
                "p": self.p, "p_gg": self.p_gg, "partial_eta_sq": self.partial_eta_sq,
                "significant": self.significant, "message": self.message,
                "mauchly": {"W": s.mauchly_w, "chi2": s.chi2, "dof": s.dof, "p": s.p},
                "epsilon_gg": s.epsilon_gg}


@dataclass(frozen=True)
class AnovaResult:
    """:func:`rm_anova`'s result."""

    method: str                      #: 'subject_means' | 'mixed'
    factors: tuple[str, ...]
    levels: tuple[tuple[str, ...], ...]
    subjects: tuple[str, ...]        #: subjects in the analysis
    dropped: tuple[str, ...]         #: subjects left out (a cell missing)
    effects: tuple[Effect, ...]
    message: str = ""                #: '' or why no test at all

    @property
    def n_subjects(self) -> int:
        return len(self.subjects)

    def effect(self, name: str) -> Effect:
        for e in self.effects:
            if e.effect == name:
                return e
        raise KeyError(f"effect {name!r} not in {[e.effect for e in self.effects]}")

    def to_dict(self) -> dict:
        return {"method": self.method, "factors": list(self.factors),
                "levels": {f: list(lv) for f, lv in zip(self.factors, self.levels)},
                "n_subjects": self.n_subjects, "subjects": list(self.subjects),
                "dropped_subjects": list(self.dropped), "message": self.message,
                "effects": [e.to_dict() for e in self.effects]}


def orthonormal_contrasts(k: int) -> np.ndarray:
    """(k − 1, k) orthonormal contrasts (rows orthonormal, each orthogonal to the ones vector)."""
    a = np.column_stack([np.ones(k), np.eye(k)[:, : k - 1]])
    q, _ = np.linalg.qr(a)
    return q[:, 1:k].T


def effect_matrix(sizes: tuple[int, ...], members: tuple[int, ...]) -> np.ndarray:
    """M_E of the module docstring: Kronecker product of contrasts (factors in ``members``) and
    normalised averaging rows (the others), for cells in C order of factors of ``sizes``."""
    m = np.ones((1, 1))
    for i, k in enumerate(sizes):
        part = orthonormal_contrasts(k) if i in members else np.ones((1, k)) / math.sqrt(k)
        m = np.kron(m, part)
    return m


def _scale(y: np.ndarray) -> float:
    return max(float(np.max(np.abs(y))) if y.size else 0.0, 1e-12)


def sphericity(z: np.ndarray) -> Sphericity:
    """Mauchly's test and Greenhouse–Geisser ε of contrast scores ``z`` (n, p)."""
    from scipy import stats as _st

    n, p = z.shape
    if p == 1:   # one degree of freedom: sphericity holds trivially
        return Sphericity(1.0, 0.0, 0.0, float("nan"), 1.0)
    if n - 1 < p:
        return Sphericity(*(float("nan"),) * 5)
    s = np.cov(z, rowvar=False)
    tr = float(np.trace(s))
    if tr <= 0:
        return Sphericity(*(float("nan"),) * 5)
    eps = tr * tr / (p * float(np.trace(s @ s)))
    w = float(np.linalg.det(s)) / (tr / p) ** p
    dof = p * (p + 1) / 2 - 1
    if w <= 0:
        return Sphericity(max(w, 0.0), float("inf"), dof, 0.0, eps)
    chi2 = -(n - 1 - (2 * p * p + p + 2) / (6 * p)) * math.log(w)
    return Sphericity(w, chi2, dof, float(_st.chi2.sf(chi2, dof)), eps)


def _effects_from_contrasts(cm: CellMeans) -> list[tuple[str, np.ndarray, float, float, float]]:
    """(name, z, SS_E, SS_E×S, p) of every effect of ``cm`` (main effects first, then interactions)."""
    sizes = tuple(len(lv) for lv in cm.levels)
    out = []
    for order in range(1, len(sizes) + 1):
        for members in itertools.combinations(range(len(sizes)), order):
            z = cm.y @ effect_matrix(sizes, members).T
            zbar = z.mean(axis=0)
            ss_e = cm.n * float(zbar @ zbar)
            ss_err = float(((z - zbar) ** 2).sum())
            out.append((":".join(cm.factors[i] for i in members), z, ss_e, ss_err, z.shape[1]))
    return out


def rm_anova(cm: CellMeans) -> AnovaResult:
    """Univariate repeated-measures ANOVA on per-subject cell means (statsmodels ``AnovaRM``),
    every main effect and interaction, with Mauchly's test and the Greenhouse–Geisser ε."""
    from scipy import stats as _st

    if cm.n < MIN_SUBJECTS:
        return AnovaResult("subject_means", cm.factors, cm.levels, cm.subjects, cm.dropped, (),
                           f"{N_TOO_SMALL} ({cm.n} subject{'s' if cm.n != 1 else ''} with every cell; "
                           f"at least {MIN_SUBJECTS} needed)")
    parts = _effects_from_contrasts(cm)
    tol = (REL_TOL * _scale(cm.y)) ** 2 * cm.n
    degenerate = any(ss_err <= tol for _, _, _, ss_err, _ in parts)
    table = None if degenerate else _anova_rm_table(cm)
    effects = []
    for name, z, ss_e, ss_err, p in parts:
        df_num, df_den = float(p), float(p * (cm.n - 1))
        sph = sphericity(z)
        if ss_err <= tol:
            effects.append(Effect(name, df_num, df_den, float("nan"), float("nan"), float("nan"),
                                  float("nan"), sph, NO_VARIANCE))
            continue
        F, pval = table[name] if table is not None else (float("nan"), float("nan"))
        eps = sph.epsilon_gg
        p_gg = (float(_st.f.sf(F, eps * df_num, eps * df_den)) if math.isfinite(eps) else float("nan"))
        effects.append(Effect(name, df_num, df_den, F, pval, p_gg, ss_e / (ss_e + ss_err), sph))
    return AnovaResult("subject_means", cm.factors, cm.levels, cm.subjects, cm.dropped, tuple(effects))


def _anova_rm_table(cm: CellMeans) -> dict[str, tuple[float, float]]:
    """effect name → (F, p) from statsmodels' ``AnovaRM`` on the cell means."""
    import pandas as pd
    from statsmodels.stats.anova import AnovaRM

    rows = []
    cols = [f"f{i}" for i in range(len(cm.factors))]   # safe column names for the formula
    for si, s in enumerate(cm.subjects):
        for ci, cell in enumerate(cm.cells):
            rows.append((s, *cell, float(cm.y[si, ci])))
    df = pd.DataFrame(rows, columns=["subject", *cols, "value"])
    res = AnovaRM(df, "value", "subject", within=cols).fit().anova_table
    rename = dict(zip(cols, cm.factors))
    out = {}
    for idx, r in res.iterrows():
        name = ":".join(rename[c] for c in str(idx).split(":"))
        out[name] = (float(r["F Value"]), float(r["Pr > F"]))
    return out


# ------------------------------------------------------------------------------------------
# Tukey post-hoc comparisons

@dataclass(frozen=True)
class PairComparison:
    """B − A of one pair of cells (per-subject means)."""

    a: str
    b: str
    mean_a: float
    mean_b: float
    diff: float                 #: mean of B − A over subjects
    diff_sd: float              #: sample SD of the per-subject B − A
    q: float                    #: studentised range statistic
    p: float                    #: Tukey-adjusted p (NaN with a message)
    d_z: float                  #: Cohen's d_z = diff/diff_sd
    message: str = ""

    @property
    def significant(self) -> bool | None:
        return None if not math.isfinite(self.p) else bool(self.p < ALPHA)

    def to_dict(self) -> dict:
        return {"a": self.a, "b": self.b, "mean_a": self.mean_a, "mean_b": self.mean_b,
                "diff": self.diff, "diff_sd": self.diff_sd, "q": self.q, "p": self.p,
                "d_z": self.d_z, "significant": self.significant, "message": self.message}


@dataclass(frozen=True)
class TukeyResult:
    """:func:`tukey_rm`'s result: every pair of the k cells."""

    names: tuple[str, ...]          #: cell names ('noload:mono', …)
    means: tuple[float, ...]        #: mean over subjects of each cell
    n_subjects: int
    df: float                       #: (k − 1)(n − 1)
    mse: float                      #: error mean square (cells × subjects)
    pairs: tuple[PairComparison, ...]
    message: str = ""

    def pair(self, a: str, b: str) -> PairComparison:
        for c in self.pairs:
            if (c.a, c.b) == (a, b):
                return c
            if (c.a, c.b) == (b, a):
                return PairComparison(a, b, c.mean_b, c.mean_a, -c.diff, c.diff_sd, c.q, c.p, -c.d_z, c.message)
        raise KeyError(f"pair {a!r}, {b!r} not in {list(self.names)}")

    def matrix(self) -> np.ndarray:
        """(k, k) Tukey p values (NaN on the diagonal and where not computed)."""
        k = len(self.names)
        out = np.full((k, k), np.nan)
        idx = {n: i for i, n in enumerate(self.names)}
        for c in self.pairs:
            out[idx[c.a], idx[c.b]] = out[idx[c.b], idx[c.a]] = c.p
        return out

    @property
    def significant_pairs(self) -> list[tuple[str, str]]:
        return [(c.a, c.b) for c in self.pairs if c.significant]

    def to_dict(self) -> dict:
        return {"names": list(self.names), "means": list(self.means), "n_subjects": self.n_subjects,
                "df": self.df, "mse": self.mse, "message": self.message,
                "pairs": [c.to_dict() for c in self.pairs],
                "significant_pairs": [list(p) for p in self.significant_pairs]}


def tukey_rm(cm: CellMeans, factors: tuple[str, ...] | None = None, reference: str | None = None) -> TukeyResult:
    """Tukey HSD over the cells of ``factors`` (default: all of ``cm``'s; other factors averaged
    per subject), with the repeated-measures error term (module docstring). ``reference``: a
    cell name; then only the pairs with that cell are computed (the p values are the same: the
    family is still all k cells)."""
    from scipy import stats as _st

    factors = tuple(factors or cm.factors)
    for f in factors:
        if f not in cm.factors:
            raise ValueError(f"factor {f!r} is not one of {cm.factors}")
    keep = [cm.factors.index(f) for f in factors]
    sizes = [len(lv) for lv in cm.levels]
    y = cm.y.reshape((cm.n, *sizes)) if cm.n else np.zeros((0, *sizes))
    other = tuple(i + 1 for i in range(len(sizes)) if i not in keep)
    y = y.mean(axis=other) if other else y
    # the remaining axes are in the order of sorted(keep): put them in the order of ``factors``
    y = np.transpose(y, [0] + [1 + sorted(keep).index(i) for i in keep]).reshape(cm.n, -1)
    names = tuple(":".join(c) for c in itertools.product(*[cm.levels[i] for i in keep]))
    k, n = len(names), cm.n
    means = tuple(float(v) for v in (y.mean(axis=0) if n else np.full(k, np.nan)))
    nan = float("nan")
    if n < MIN_SUBJECTS:
        msg = f"{N_TOO_SMALL} ({n} subject{'s' if n != 1 else ''} with every cell; at least {MIN_SUBJECTS} needed)"
        pairs = tuple(PairComparison(names[i], names[j], means[i], means[j], means[j] - means[i], nan, nan,
                                     nan, nan, msg) for i, j in itertools.combinations(range(k), 2))
        return TukeyResult(names, means, n, nan, nan, pairs, msg)
    z = y @ orthonormal_contrasts(k).T
    ss_err = float(((z - z.mean(axis=0)) ** 2).sum())
    df = float((k - 1) * (n - 1))
    mse = ss_err / df
    tol = (REL_TOL * _scale(y)) ** 2 * n
    pairs = []
    if reference is not None and reference not in names:
        raise ValueError(f"reference: {reference!r} is not one of {names}")
    for i, j in itertools.combinations(range(k), 2):
        if reference is not None and reference not in (names[i], names[j]):
            continue
        d = y[:, j] - y[:, i]
        dm, dsd = float(d.mean()), float(d.std(ddof=1))
        dsd_ok = dsd * dsd * (n - 1) > tol
        if ss_err <= tol:
            pairs.append(PairComparison(names[i], names[j], means[i], means[j], dm, dsd, nan, nan, nan, NO_VARIANCE))
            continue
        q = abs(dm) / math.sqrt(mse / n)
        pairs.append(PairComparison(names[i], names[j], means[i], means[j], dm, dsd, q,
                                    float(_st.studentized_range.sf(q, k, df)),
                                    dm / dsd if dsd_ok else nan))
    return TukeyResult(names, means, n, df, mse, tuple(pairs), NO_VARIANCE if ss_err <= tol else "")


# ------------------------------------------------------------------------------------------
# two designs: the paired test of the status line

@dataclass(frozen=True)
class PairedTest:
    """Paired test of per-subject means b − a (:func:`paired_test`)."""

    n: int
    diff_mean: float
    diff_sd: float
    t: float
    p: float
    message: str = ""           #: '' or "n too small (…)" / "no variance"


def paired_test(a: np.ndarray, b: np.ndarray) -> PairedTest:
    """Paired t-test of per-subject means (1-D arrays) on b − a = the one-way repeated-measures
    ANOVA with two levels (F = t²); subjects where either is NaN are left out. Fewer than
    :data:`MIN_SUBJECTS` subjects, or differences without variance (relative to the data's
    scale), give p = NaN and a message instead of a p value."""
    # Student's t survival function as scipy.stats.t.sf computes it (its _sf is special.stdtr(df, −t)),
    # without importing scipy.stats (≈ 1 s of the app's start-up)
    from scipy.special import stdtr

    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    n = int(ok.sum())
    d = b[ok] - a[ok]
    dm = float(d.mean()) if n else float("nan")
    dsd = float(d.std(ddof=1)) if n > 1 else float("nan")
    nan = float("nan")
    if n < MIN_SUBJECTS:
        return PairedTest(n, dm, dsd, nan, nan, f"{N_TOO_SMALL} ({n} subject{'s' if n != 1 else ''})")
    scale = max(float(np.max(np.abs(np.concatenate([a[ok], b[ok]])))), 1e-12)
    if not dsd > REL_TOL * scale:
        return PairedTest(n, dm, dsd, nan, nan, NO_VARIANCE)
    t = dm / (dsd / math.sqrt(n))
    return PairedTest(n, dm, dsd, t, float(2.0 * stdtr(n - 1, -abs(t))))


def paired_t_test(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(t, two-sided p) of :func:`paired_test` with ``a − b`` (NaN where it gives no p)."""
    r = paired_test(b, a)
    return r.t, r.p


# ------------------------------------------------------------------------------------------
# the nested/mixed alternative (cross-check)

def rm_anova_mixed(subject, values, factor) -> Effect:
    """One-way repeated-measures test on every trial with a linear mixed model (statsmodels
    ``MixedLM``, REML): fixed effect of ``factor``, random intercept per subject and a random
    subject × level effect (variance component), trials as replicates. The Wald test of the
    factor's coefficients gives F = χ²/(k − 1); the denominator degrees of freedom are the
    containment ones, (k − 1)(n − 1) (exact for balanced data). No sphericity correction
    (the model assumes compound symmetry)."""
    import pandas as pd
    import statsmodels.formula.api as smf
    from scipy import stats as _st

    df = pd.DataFrame({"subject": np.asarray(subject).astype(str), "value": np.asarray(values, float),
                       "level": np.asarray(factor).astype(str)}).dropna()
    levels = sorted(df["level"].unique())
    k, n = len(levels), df["subject"].nunique()
    nan = float("nan")
    sph = Sphericity(nan, nan, nan, nan, nan)
    if n < MIN_SUBJECTS:
        return Effect("level", k - 1, (k - 1) * (n - 1), nan, nan, nan, nan, sph, f"{N_TOO_SMALL} ({n} subjects)")
    model = smf.mixedlm("value ~ C(level)", df, groups="subject", re_formula="1",
                        vc_formula={"cell": "0 + C(level)"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = model.fit(reml=True)
    note = "; ".join(sorted({str(w.message).splitlines()[0] for w in caught}))
    names = [c for c in fit.fe_params.index if c.startswith("C(level)")]
    r = np.zeros((len(names), len(fit.fe_params)))
    for i, c in enumerate(names):
        r[i, list(fit.fe_params.index).index(c)] = 1.0
    beta = r @ fit.fe_params.to_numpy()
    cov = r @ fit.cov_params().loc[fit.fe_params.index, fit.fe_params.index].to_numpy() @ r.T
    chi2 = float(beta @ np.linalg.solve(cov, beta))
    F = chi2 / (k - 1)
    df_den = float((k - 1) * (n - 1))
    p = float(_st.f.sf(F, k - 1, df_den))
    return Effect("level", float(k - 1), df_den, F, p, p, nan, sph, note)
