"""The design calculator's core: load a stored grid once, re-evaluate it for any settings.

``load_grid(db_path, source)`` reads ``v_simulations`` (and ``trials``) of one source into numpy
arrays of shape (configurations, trials) per condition; ``evaluate(grid, settings)`` computes, per
trial first and then mean ± SD over trials (SPEC §5), every figure of the calculator for the
configurations of ``settings.condition``: one row per device × label (unassisted excluded, ideal
included). Columns are listed in :data:`COLUMNS` and documented in docs/calculator.md.

Conventions (SPEC §5): power W/kg of body mass, both legs summed; device power = hip + knee;
masses (kg) and segment inertias about the hip (kg·m²) count both sides; a missing value in the
source (NULL) propagates as null, never as zero. Ideal devices are shown but are not on any front
(they are unbounded references).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from . import browning, maf, pareto, power, stats
from .settings import Settings

DEVICE_ORDER = ("mono", "bi")

#: Per-trial quantities read from ``v_simulations`` (all W/kg, N·m or %).
SIM_QUANTITIES = (
    "metabolic_w_per_kg", "metabolic_reduction_pct", "unassisted_metabolic_w_per_kg",
    "hip_abs_power_w_per_kg", "knee_abs_power_w_per_kg",
    "hip_pos_power_w_per_kg", "knee_pos_power_w_per_kg",
    "hip_neg_power_w_per_kg", "knee_neg_power_w_per_kg",
    "hip_max_pos_power_w_per_kg", "knee_max_pos_power_w_per_kg",
    "hip_peak_torque_nm", "knee_peak_torque_nm", "reserve_rms_nm",
)

#: Columns of :func:`evaluate`'s frame, in order.
COLUMNS = (
    "condition", "device", "label", "hip_limit_nm", "knee_limit_nm", "is_ideal", "n_trials",
    "metabolic_w_per_kg_mean", "metabolic_w_per_kg_sd",
    "reduction_pct_mean", "reduction_pct_sd",
    "penalty_w_per_kg_mean", "penalty_w_per_kg_sd",
    "penalty_waist_w_per_kg", "penalty_thigh_w_per_kg", "penalty_shank_w_per_kg",
    "reduction_penalised_pct_mean", "reduction_penalised_pct_sd",
    "hip_power_w_per_kg_mean", "hip_power_w_per_kg_sd",
    "knee_power_w_per_kg_mean", "knee_power_w_per_kg_sd",
    "power_w_per_kg_mean", "power_w_per_kg_sd",
    "power_regen_w_per_kg_mean", "power_regen_w_per_kg_sd",
    "regen_power_w_per_kg_mean", "pos_power_w_per_kg_mean", "max_pos_power_w_per_kg_mean",
    "maf_w_per_kg", "maf_w_per_kg_sd", "maf_regen_w_per_kg", "maf_regen_w_per_kg_sd",
    "transmission_hip", "transmission_knee",
    "thigh_inertia_kg_m2", "shank_inertia_kg_m2",
    "waist_mass_kg", "thigh_mass_kg", "shank_mass_kg",
    "front", "front_raw", "front_all", "front_all_raw",
)


@dataclass
class ConditionGrid:
    """All simulations of one source and condition, as (configurations, trials) arrays."""

    condition: str
    devices: np.ndarray            #: (c,) 'mono' | 'bi'
    labels: np.ndarray             #: (c,)
    hip_limit_nm: np.ndarray       #: (c,) NaN = unlimited
    knee_limit_nm: np.ndarray      #: (c,)
    is_ideal: np.ndarray           #: (c,) bool
    subject_ids: np.ndarray        #: (t,)
    trials: np.ndarray             #: (t,) trial numbers
    body_mass_kg: np.ndarray       #: (t,)
    toe_off_pct: np.ndarray        #: (t,)
    unassisted_w_per_kg: np.ndarray  #: (t,) MC_u of each trial
    q: dict[str, np.ndarray]       #: quantity → (c, t), NaN where missing
    ran: np.ndarray                #: (c, t) bool, False where not run / absent
    # settings-independent derived arrays (cached at load)
    hip_abs: np.ndarray = field(init=False)
    knee_abs: np.ndarray = field(init=False)
    pos: np.ndarray = field(init=False)
    neg: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        q = self.q
        self.hip_abs = power.abs_power_w_per_kg(q["hip_abs_power_w_per_kg"], q["hip_pos_power_w_per_kg"],
                                                q["hip_neg_power_w_per_kg"])
        self.knee_abs = power.abs_power_w_per_kg(q["knee_abs_power_w_per_kg"], q["knee_pos_power_w_per_kg"],
                                                 q["knee_neg_power_w_per_kg"])
        hip_pos = power.pos_power_w_per_kg(q["hip_pos_power_w_per_kg"], self.hip_abs, q["hip_neg_power_w_per_kg"])
        knee_pos = power.pos_power_w_per_kg(q["knee_pos_power_w_per_kg"], self.knee_abs,
                                            q["knee_neg_power_w_per_kg"])
        self.pos = hip_pos + knee_pos
        self.neg = q["hip_neg_power_w_per_kg"] + q["knee_neg_power_w_per_kg"]
        self.power = self.hip_abs + self.knee_abs
        self.max_pos = q["hip_max_pos_power_w_per_kg"] + q["knee_max_pos_power_w_per_kg"]
        # fallback limit for ideal devices without a stored peak torque: the grid's largest limit
        self.fallback_limit = {}
        for dev in np.unique(self.devices):
            sel = self.devices == dev
            self.fallback_limit[dev] = (
                float(np.nanmax(self.hip_limit_nm[sel])) if np.isfinite(self.hip_limit_nm[sel]).any() else np.nan,
                float(np.nanmax(self.knee_limit_nm[sel])) if np.isfinite(self.knee_limit_nm[sel]).any() else np.nan,
            )

    @property
    def n_configs(self) -> int:
        return int(self.labels.shape[0])

    @property
    def n_trials(self) -> int:
        return int(self.trials.shape[0])

    def index(self, device: str, label: str) -> int:
        hits = np.flatnonzero((self.devices == device) & (self.labels == label))
        if hits.size == 0:
            raise ValueError(f"design: {device}:{label} is not in the {self.condition} grid")
        return int(hits[0])


@dataclass
class Grid:
    """One source of a store, loaded into memory (see :func:`load_grid`)."""

    db_path: str
    source: str
    conditions: dict[str, ConditionGrid]
    has_profiles: bool
    provenance: dict[str, str]
    status_counts: dict[str, int]

    def condition(self, condition: str) -> ConditionGrid:
        if condition not in self.conditions:
            raise ValueError(f"condition: {condition!r} has no simulations in source "
                             f"{self.source!r} (available: {sorted(self.conditions)})")
        return self.conditions[condition]


def list_sources(db_path: str | Path) -> list[str]:
    """Sources present in a store (see :func:`exopareto.store.list_sources`)."""
    from exopareto.store import list_sources as _list_sources

    return _list_sources(db_path)


def _label_sort_key(device: str, label: str, hip: float, knee: float) -> tuple:
    dev = DEVICE_ORDER.index(device) if device in DEVICE_ORDER else len(DEVICE_ORDER)
    ideal = 0 if label == "ideal" else 1
    h = -hip if np.isfinite(hip) else -np.inf
    k = -knee if np.isfinite(knee) else -np.inf
    return (dev, ideal, h, k, label)


def _condition_grid(cond: str, df: pl.DataFrame) -> ConditionGrid:
    unassisted = df.filter(pl.col("device") == "none")
    assisted = df.filter(pl.col("device") != "none")
    trial_keys = (df.select("subject_id", "trial").unique().sort("subject_id", "trial"))
    subj = trial_keys["subject_id"].to_numpy().astype(str)
    trl = trial_keys["trial"].to_numpy().astype(int)
    tindex = {(s, int(t)): i for i, (s, t) in enumerate(zip(subj, trl))}
    cfgs = (assisted.group_by("device", "label")
            .agg(pl.col("hip_limit_nm").first(), pl.col("knee_limit_nm").first()))
    rows = [(r["device"], r["label"],
             np.nan if r["hip_limit_nm"] is None else float(r["hip_limit_nm"]),
             np.nan if r["knee_limit_nm"] is None else float(r["knee_limit_nm"]))
            for r in cfgs.iter_rows(named=True)]
    rows.sort(key=lambda r: _label_sort_key(*r))
    cindex = {(d, l): i for i, (d, l, _, _) in enumerate(rows)}
    nc, nt = len(rows), len(subj)
    q = {name: np.full((nc, nt), np.nan) for name in SIM_QUANTITIES}
    ran = np.zeros((nc, nt), bool)
    ci = np.array([cindex[(d, l)] for d, l in zip(assisted["device"], assisted["label"])], int)
    ti = np.array([tindex[(s, int(t))] for s, t in zip(assisted["subject_id"], assisted["trial"])], int)
    for name in SIM_QUANTITIES:
        if name in assisted.columns:
            q[name][ci, ti] = assisted[name].cast(pl.Float64).fill_null(np.nan).to_numpy()
    ran[ci, ti] = (assisted["status"] != "not_run").to_numpy()
    for name in SIM_QUANTITIES:
        q[name][~ran] = np.nan
    meta = df.group_by("subject_id", "trial").agg(pl.col("body_mass_kg").first(), pl.col("toe_off_pct").first())
    body = np.full(nt, np.nan)
    toe = np.full(nt, np.nan)
    for r in meta.iter_rows(named=True):
        i = tindex[(r["subject_id"], int(r["trial"]))]
        body[i] = np.nan if r["body_mass_kg"] is None else r["body_mass_kg"]
        toe[i] = np.nan if r["toe_off_pct"] is None else r["toe_off_pct"]
    mcu = np.full(nt, np.nan)
    for r in unassisted.iter_rows(named=True):
        if r["metabolic_w_per_kg"] is not None and r["status"] != "not_run":
            mcu[tindex[(r["subject_id"], int(r["trial"]))]] = r["metabolic_w_per_kg"]
    # fall back to the view's unassisted column where the unassisted row itself is absent
    fill = q["unassisted_metabolic_w_per_kg"]
    with np.errstate(invalid="ignore"):
        col = np.nanmax(np.where(np.isfinite(fill), fill, -np.inf), axis=0) if nc else np.full(nt, -np.inf)
    mcu = np.where(np.isnan(mcu) & np.isfinite(col), col, mcu)
    # reduction % = 100·(MR_u − MR)/MR_u (SPEC §4), where the view did not provide it
    with np.errstate(invalid="ignore", divide="ignore"):
        derived = 100.0 * (mcu[None, :] - q["metabolic_w_per_kg"]) / mcu[None, :]
    red = q["metabolic_reduction_pct"]
    q["metabolic_reduction_pct"] = np.where(np.isnan(red), derived, red)
    q["unassisted_metabolic_w_per_kg"] = np.broadcast_to(mcu, (nc, nt)).copy()
    return ConditionGrid(
        condition=cond,
        devices=np.array([r[0] for r in rows], dtype=object),
        labels=np.array([r[1] for r in rows], dtype=object),
        hip_limit_nm=np.array([r[2] for r in rows], float),
        knee_limit_nm=np.array([r[3] for r in rows], float),
        is_ideal=np.array([r[1] == "ideal" for r in rows], bool),
        subject_ids=subj, trials=trl, body_mass_kg=body, toe_off_pct=toe,
        unassisted_w_per_kg=mcu, q=q, ran=ran,
    )


def grid_from_frame(sims: pl.DataFrame, source: str = "memory", db_path: str = "",
                    has_profiles: bool = False, provenance: dict | None = None) -> Grid:
    """Build a :class:`Grid` from a frame with ``v_simulations`` columns (+ body_mass_kg, toe_off_pct)."""
    for col in ("body_mass_kg", "toe_off_pct", "unassisted_metabolic_w_per_kg", "status"):
        if col not in sims.columns:
            sims = sims.with_columns(pl.lit(None, dtype=pl.Float64 if col != "status" else pl.Utf8).alias(col))
    sims = sims.with_columns(pl.col("status").fill_null("ok"))
    conds = {}
    for cond in ("noload", "loaded"):
        part = sims.filter(pl.col("condition") == cond)
        if part.height and part.filter(pl.col("device") != "none").height:
            conds[cond] = _condition_grid(cond, part)
    counts = dict(sims.group_by("status").len().iter_rows())
    return Grid(db_path=str(db_path), source=source, conditions=conds, has_profiles=has_profiles,
                provenance=dict(provenance or {}), status_counts={k: int(v) for k, v in counts.items()})


def load_grid(db_path: str | Path, source: str) -> Grid:
    """Read one source of a store (``v_simulations`` with each trial's mass and toe-off) into memory."""
    from exopareto.store import read_simulations, source_summary

    cols = (("source", "subject_id", "trial", "condition", "device", "label",
             "hip_limit_nm", "knee_limit_nm", "status", "body_mass_kg", "toe_off_pct") + SIM_QUANTITIES)
    sims = read_simulations(db_path, source, cols)
    has_profiles, prov = source_summary(db_path, source)
    return grid_from_frame(sims, source=source, db_path=str(db_path), has_profiles=has_profiles,
                           provenance=prov)


# --------------------------------------------------------------------------------------------
# evaluation


def transmission_ratios(cg: ConditionGrid, settings: Settings) -> tuple[np.ndarray, np.ndarray]:
    """(N_hip, N_knee), each (c, t): fixed by the user, else T_limit/T_m (ideal: trial peak torque)."""
    out = []
    for joint, fixed, limit in (("hip", settings.transmission_ratio_hip, cg.hip_limit_nm),
                                ("knee", settings.transmission_ratio_knee, cg.knee_limit_nm)):
        if fixed is not None:
            out.append(np.full((cg.n_configs, cg.n_trials), float(fixed)))
            continue
        k = 0 if joint == "hip" else 1
        fallback = np.array([cg.fallback_limit[d][k] for d in cg.devices], float)
        peak = cg.q[f"{joint}_peak_torque_nm"]
        lim = np.where(np.isfinite(limit)[:, None], limit[:, None],
                       np.where(np.isfinite(peak), peak, fallback[:, None]))
        out.append(power.auto_transmission_ratio(lim, settings.motor_peak_torque_nm))
    return out[0], out[1]


def _device_masses(cg: ConditionGrid, settings: Settings):
    """Per-config (c,) masses both sides (kg) and CoM distances from the hip (m)."""
    cache = {d: settings.device_masses(d) for d in DEVICE_ORDER}
    get = lambda attr: np.array([getattr(cache[d], attr) for d in cg.devices], float)  # noqa: E731
    m_waist = 2.0 * get("waist_mass_kg")
    m_thigh = 2.0 * get("thigh_mass_kg")
    m_shank = 2.0 * get("shank_mass_kg")
    c_thigh = get("thigh_com_m")
    c_shank = get("shank_com_below_knee_m") + settings.thigh_length_m
    return m_waist, m_thigh, m_shank, c_thigh, c_shank


def evaluate_arrays(cg: ConditionGrid, settings: Settings) -> dict[str, np.ndarray]:
    """Per-trial arrays (c, t) of every settings-dependent figure (for tests and the report)."""
    n_hip, n_knee = transmission_ratios(cg, settings)
    m_waist, m_thigh, m_shank, c_thigh, c_shank = _device_masses(cg, settings)
    i_m = settings.rotor_inertia_kg_m2
    # segment inertias about the hip, both sides (SPEC §5)
    i_thigh = 2.0 * browning.segment_inertia_about_hip_kg_m2(i_m, n_hip, m_thigh[:, None] / 2.0, c_thigh[:, None])
    i_shank = 2.0 * browning.segment_inertia_about_hip_kg_m2(i_m, n_knee, m_shank[:, None] / 2.0, c_shank[:, None])
    mcu = cg.unassisted_w_per_kg[None, :]
    leg = settings.unloaded_leg_inertia_kg_m2
    variant = settings.browning_variant
    pen_waist = np.broadcast_to(browning.delta_mc_waist_w_per_kg(m_waist)[:, None], i_thigh.shape)
    pen_thigh = browning.delta_mc_thigh_w_per_kg(m_thigh[:, None], i_thigh, mcu, leg, variant)
    pen_shank = browning.delta_mc_shank_w_per_kg(m_shank[:, None], i_shank, mcu, leg, variant)
    penalty = pen_waist + pen_thigh + pen_shank
    mr = cg.q["metabolic_w_per_kg"]
    with np.errstate(invalid="ignore", divide="ignore"):
        red_pen = 100.0 * (mcu - (mr + penalty)) / mcu
    eta = settings.regen_efficiency
    power_regen = (power.power_with_regeneration_w_per_kg(cg.hip_abs, cg.q["hip_neg_power_w_per_kg"], eta)
                   + power.power_with_regeneration_w_per_kg(cg.knee_abs, cg.q["knee_neg_power_w_per_kg"], eta))
    carry = maf.carrying_cost_w_per_kg({"waist": m_waist[:, None], "thigh": m_thigh[:, None],
                                        "shank": m_shank[:, None]},
                                       {"thigh": i_thigh, "shank": i_shank}, cg.body_mass_kg[None, :])
    maf0 = maf.maf_w_per_kg(cg.pos, cg.neg, carry, eta=0.0)
    maf_eta = maf.maf_w_per_kg(cg.pos, cg.neg, carry, eta=eta)
    nan = ~cg.ran
    out = {
        "transmission_hip": n_hip, "transmission_knee": n_knee,
        "thigh_inertia_kg_m2": i_thigh, "shank_inertia_kg_m2": i_shank,
        "penalty_waist": pen_waist, "penalty_thigh": pen_thigh, "penalty_shank": pen_shank,
        "penalty": penalty, "reduction_penalised": red_pen, "power_regen": power_regen,
        "carrying_cost": carry, "maf": maf0, "maf_regen": maf_eta,
    }
    for k in ("penalty_waist", "penalty_thigh", "penalty_shank", "penalty", "reduction_penalised",
              "power_regen", "maf", "maf_regen"):
        out[k] = np.where(nan, np.nan, out[k])
    out.update(m_waist=m_waist, m_thigh=m_thigh, m_shank=m_shank)
    return out


def evaluate(grid: Grid, settings: Settings) -> pl.DataFrame:
    """One row per device × label of ``settings.condition``; columns :data:`COLUMNS`."""
    settings.validate()
    cg = grid.condition(settings.condition)
    a = evaluate_arrays(cg, settings)
    m, sd = stats.nanmean, stats.nansd
    red = cg.q["metabolic_reduction_pct"]
    red_mean = m(red)
    pen_red_mean = m(a["reduction_penalised"])
    power_mean = m(cg.power)
    regen_mean = m(a["power_regen"])
    eligible = ~cg.is_ideal
    groups = cg.devices.astype(str)
    allg = np.zeros(cg.n_configs, int)
    data = {
        "condition": [cg.condition] * cg.n_configs,
        "device": cg.devices.astype(str).tolist(),
        "label": cg.labels.astype(str).tolist(),
        "hip_limit_nm": cg.hip_limit_nm, "knee_limit_nm": cg.knee_limit_nm,
        "is_ideal": cg.is_ideal,
        "n_trials": stats.count_finite(red).astype(np.int64),
        "metabolic_w_per_kg_mean": m(cg.q["metabolic_w_per_kg"]),
        "metabolic_w_per_kg_sd": sd(cg.q["metabolic_w_per_kg"]),
        "reduction_pct_mean": red_mean, "reduction_pct_sd": sd(red),
        "penalty_w_per_kg_mean": m(a["penalty"]), "penalty_w_per_kg_sd": sd(a["penalty"]),
        "penalty_waist_w_per_kg": m(a["penalty_waist"]),
        "penalty_thigh_w_per_kg": m(a["penalty_thigh"]),
        "penalty_shank_w_per_kg": m(a["penalty_shank"]),
        "reduction_penalised_pct_mean": pen_red_mean,
        "reduction_penalised_pct_sd": sd(a["reduction_penalised"]),
        "hip_power_w_per_kg_mean": m(cg.hip_abs), "hip_power_w_per_kg_sd": sd(cg.hip_abs),
        "knee_power_w_per_kg_mean": m(cg.knee_abs), "knee_power_w_per_kg_sd": sd(cg.knee_abs),
        "power_w_per_kg_mean": power_mean, "power_w_per_kg_sd": sd(cg.power),
        "power_regen_w_per_kg_mean": regen_mean, "power_regen_w_per_kg_sd": sd(a["power_regen"]),
        "regen_power_w_per_kg_mean": m(cg.neg),
        "pos_power_w_per_kg_mean": m(cg.pos),
        "max_pos_power_w_per_kg_mean": m(cg.max_pos),
        "maf_w_per_kg": m(a["maf"]), "maf_w_per_kg_sd": sd(a["maf"]),
        "maf_regen_w_per_kg": m(a["maf_regen"]), "maf_regen_w_per_kg_sd": sd(a["maf_regen"]),
        "transmission_hip": m(a["transmission_hip"]), "transmission_knee": m(a["transmission_knee"]),
        "thigh_inertia_kg_m2": m(a["thigh_inertia_kg_m2"]), "shank_inertia_kg_m2": m(a["shank_inertia_kg_m2"]),
        "waist_mass_kg": a["m_waist"], "thigh_mass_kg": a["m_thigh"], "shank_mass_kg": a["m_shank"],
        "front": pareto.front_membership(pen_red_mean, regen_mean, groups, eligible),
        "front_raw": pareto.front_membership(red_mean, power_mean, groups, eligible),
        "front_all": pareto.front_membership(pen_red_mean, regen_mean, allg, eligible),
        "front_all_raw": pareto.front_membership(red_mean, power_mean, allg, eligible),
    }
    schema = {k: (pl.Boolean if k.startswith("front") or k == "is_ideal" else
                  pl.Utf8 if k in ("condition", "device", "label") else
                  pl.Int64 if k == "n_trials" else pl.Float64) for k in COLUMNS}
    df = pl.DataFrame(data, schema=schema)
    return df.fill_nan(None)


#: Per-trial quantities accepted by :func:`design_difference`.
TRIAL_QUANTITIES = ("reduction_pct", "reduction_penalised_pct", "power_w_per_kg", "power_regen_w_per_kg",
                    "maf_w_per_kg", "maf_regen_w_per_kg", "penalty_w_per_kg")


def per_trial(grid: Grid, settings: Settings, quantity: str) -> tuple[ConditionGrid, np.ndarray]:
    """(condition grid, (c, t) array) of one per-trial quantity of :data:`TRIAL_QUANTITIES`."""
    cg = grid.condition(settings.condition)
    if quantity == "reduction_pct":
        return cg, cg.q["metabolic_reduction_pct"]
    if quantity == "power_w_per_kg":
        return cg, cg.power
    a = evaluate_arrays(cg, settings)
    key = {"reduction_penalised_pct": "reduction_penalised", "power_regen_w_per_kg": "power_regen",
           "maf_w_per_kg": "maf", "maf_regen_w_per_kg": "maf_regen", "penalty_w_per_kg": "penalty"}.get(quantity)
    if key is None:
        raise ValueError(f"quantity: {quantity!r} is not one of {TRIAL_QUANTITIES}")
    return cg, a[key]


def design_difference(grid: Grid, settings: Settings, design_a: tuple[str, str], design_b: tuple[str, str],
                      quantity: str = "reduction_pct") -> dict:
    """Repeated-measures comparison of two designs (SPEC §5 statistics).

    Per-subject means over trials (independent samples), then the paired difference b − a:
    mean, SD, number of subjects, and a paired t-test (t, two-sided p).
    """
    cg, x = per_trial(grid, settings, quantity)
    ia, ib = cg.index(*design_a), cg.index(*design_b)
    subjects, means = stats.subject_means(x[[ia, ib]], cg.subject_ids)
    d = means[1] - means[0]
    t, p = stats.paired_t_test(means[1], means[0])
    ok = np.isfinite(d)
    return {"quantity": quantity, "design_a": ":".join(design_a), "design_b": ":".join(design_b),
            "subjects": [s for s, k in zip(subjects, ok) if k],
            "mean_a": float(stats.nanmean(means[0][ok])) if ok.any() else float("nan"),
            "mean_b": float(stats.nanmean(means[1][ok])) if ok.any() else float("nan"),
            "diff_mean": float(stats.nanmean(d)), "diff_sd": float(stats.nansd(d)),
            "n_subjects": int(ok.sum()), "t": t, "p": p}
