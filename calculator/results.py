"""Typed results of the calculator (:class:`~exopareto.calculator.chain.DesignChain`).

- :class:`TrialResults`: every settings-dependent quantity per simulation, arrays of shape
  (configurations, trials) — the per-trial figures the statistics and comparisons start from;
- :class:`DesignSummary`: one value per configuration (device × label): mean ± SD over trials and
  front memberships; :meth:`DesignSummary.to_frame` gives the table the app shows, ``solver
  report`` reads and the CSV export writes (columns :data:`COLUMNS`, docs/calculator.md);
- :class:`DesignResult`: both, with the condition grid and the settings they came from.

Units are in every name: W/kg of body mass (power, metabolic rate, penalties, MAF), % (reductions),
kg (masses, both sides), kg·m² (inertias about the hip, both sides), N·m (limits); the transmission
ratios are dimensionless. NaN (null in the frame) marks a value the source lacks.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import polars as pl

from . import stats
from .grid import ConditionGrid


@dataclass(frozen=True)
class TrialResults:
    """Settings-dependent figures per simulation: (c, t) arrays unless noted; NaN where not run."""

    transmission_hip: np.ndarray          #: N_hip [-]
    transmission_knee: np.ndarray         #: N_knee [-]
    waist_mass_kg: np.ndarray             #: (c,) device mass at the waist, both sides [kg]
    thigh_mass_kg: np.ndarray             #: (c,) on the thighs, both sides [kg]
    shank_mass_kg: np.ndarray             #: (c,) on the shanks, both sides [kg]
    thigh_com_m: np.ndarray               #: (c,) thigh unit CoM below the hip [m]
    shank_com_m: np.ndarray               #: (c,) shank unit CoM below the hip [m]
    thigh_inertia_kg_m2: np.ndarray       #: I_thigh about the hip, both sides [kg·m²]
    shank_inertia_kg_m2: np.ndarray       #: I_shank about the hip, both sides [kg·m²]
    penalty_waist_w_per_kg: np.ndarray    #: ΔMC_waist [W/kg]
    penalty_thigh_w_per_kg: np.ndarray    #: ΔMC_thigh [W/kg]
    penalty_shank_w_per_kg: np.ndarray    #: ΔMC_shank [W/kg]
    penalty_w_per_kg: np.ndarray          #: ΣΔMC [W/kg]
    reduction_penalised_pct: np.ndarray   #: 100·(MR_u − (MR + ΣΔMC))/MR_u [%]
    power_regen_w_per_kg: np.ndarray      #: consumption with regeneration Σ(mean|P| − η·p⁻) [W/kg]
    carrying_cost_w_per_kg: np.ndarray    #: Σβm/M + ΣγI/M of the MAF [W/kg]
    maf_w_per_kg: np.ndarray              #: MAF at η = 0 [W/kg]
    maf_regen_w_per_kg: np.ndarray        #: MAF at the settings' η [W/kg]


@dataclass(frozen=True)
class DesignSummary:
    """One row per configuration of one condition (mean ± SD over trials; docs/calculator.md)."""

    condition: list                        #: walking condition of every row
    device: list                           #: 'mono' | 'bi'
    label: list                            #: 'ideal' | 'Aa' … 'Ee' (or a finer grid's labels)
    hip_limit_nm: np.ndarray               #: hip torque limit [N·m], NaN = unlimited
    knee_limit_nm: np.ndarray              #: knee torque limit [N·m]
    is_ideal: np.ndarray                   #: unlimited device (a reference, never on a front)
    n_trials: np.ndarray                   #: trials with a reduction
    metabolic_w_per_kg_mean: np.ndarray    #: assisted metabolic rate [W/kg]
    metabolic_w_per_kg_sd: np.ndarray
    reduction_pct_mean: np.ndarray         #: metabolic reduction [%]
    reduction_pct_sd: np.ndarray
    penalty_w_per_kg_mean: np.ndarray      #: Browning penalty ΣΔMC [W/kg]
    penalty_w_per_kg_sd: np.ndarray
    penalty_waist_w_per_kg: np.ndarray     #: mean ΔMC_waist [W/kg]
    penalty_thigh_w_per_kg: np.ndarray     #: mean ΔMC_thigh [W/kg]
    penalty_shank_w_per_kg: np.ndarray     #: mean ΔMC_shank [W/kg]
    reduction_penalised_pct_mean: np.ndarray  #: reduction after the penalty [%]
    reduction_penalised_pct_sd: np.ndarray
    hip_power_w_per_kg_mean: np.ndarray    #: hip mean|P| [W/kg]
    hip_power_w_per_kg_sd: np.ndarray
    knee_power_w_per_kg_mean: np.ndarray   #: knee mean|P| [W/kg]
    knee_power_w_per_kg_sd: np.ndarray
    power_w_per_kg_mean: np.ndarray        #: device mean|P|, hip + knee [W/kg]
    power_w_per_kg_sd: np.ndarray
    power_regen_w_per_kg_mean: np.ndarray  #: consumption with regeneration [W/kg]
    power_regen_w_per_kg_sd: np.ndarray
    neg_power_w_per_kg_mean: np.ndarray    #: device p⁻, regenerable negative power [W/kg]
    pos_power_w_per_kg_mean: np.ndarray    #: device p⁺ [W/kg]
    max_pos_power_w_per_kg_mean: np.ndarray  #: hip + knee maximum positive power [W/kg]
    maf_w_per_kg: np.ndarray               #: mean MAF at η = 0 [W/kg]
    maf_w_per_kg_sd: np.ndarray
    maf_regen_w_per_kg: np.ndarray         #: mean MAF at the settings' η [W/kg]
    maf_regen_w_per_kg_sd: np.ndarray
    transmission_hip: np.ndarray           #: mean N_hip [-]
    transmission_knee: np.ndarray          #: mean N_knee [-]
    thigh_inertia_kg_m2: np.ndarray        #: mean I_thigh, both sides [kg·m²]
    shank_inertia_kg_m2: np.ndarray        #: mean I_shank, both sides [kg·m²]
    waist_mass_kg: np.ndarray              #: both sides [kg]
    thigh_mass_kg: np.ndarray
    shank_mass_kg: np.ndarray
    front: list                            #: non-dominated in its device (penalised vs regen power)
    front_raw: list                        #: non-dominated in its device (raw reduction vs power)
    front_all: list                        #: non-dominated across devices (penalised)
    front_all_raw: list                    #: non-dominated across devices (raw)

    def to_frame(self) -> pl.DataFrame:
        """The summary as a polars frame (columns :data:`COLUMNS`; NaN → null)."""
        data = {k: getattr(self, k) for k in COLUMNS}
        return pl.DataFrame(data, schema=FRAME_SCHEMA).fill_nan(None)


#: Columns of :meth:`DesignSummary.to_frame`, in order.
COLUMNS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(DesignSummary))
FRAME_SCHEMA = {k: (pl.Boolean if k.startswith("front") or k == "is_ideal" else
                    pl.Utf8 if k in ("condition", "device", "label") else
                    pl.Int64 if k == "n_trials" else pl.Float64) for k in COLUMNS}

#: Per-trial quantities of :meth:`DesignResult.per_trial` (and ``design_difference``).
TRIAL_QUANTITIES = ("reduction_pct", "reduction_penalised_pct", "power_w_per_kg", "power_regen_w_per_kg",
                    "maf_w_per_kg", "maf_regen_w_per_kg", "penalty_w_per_kg")


@dataclass
class DesignResult:
    """What :meth:`DesignChain.run_model <exopareto.calculator.chain.DesignChain.run_model>` returns."""

    settings: object                       #: the validated ``Settings``
    grid: ConditionGrid                    #: the condition's stored figures
    trials: TrialResults
    summary: DesignSummary
    _frame: pl.DataFrame | None = dataclasses.field(default=None, repr=False)

    @property
    def condition(self) -> str:
        return self.grid.condition

    @property
    def frame(self) -> pl.DataFrame:
        """:meth:`DesignSummary.to_frame`, built once."""
        if self._frame is None:
            self._frame = self.summary.to_frame()
        return self._frame

    def per_trial(self, quantity: str) -> np.ndarray:
        """(c, t) array [unit of the name] of one quantity of :data:`TRIAL_QUANTITIES`."""
        cg, t = self.grid, self.trials
        arrays = {"reduction_pct": lambda: cg.q["metabolic_reduction_pct"],
                  "power_w_per_kg": lambda: cg.power,
                  "reduction_penalised_pct": lambda: t.reduction_penalised_pct,
                  "power_regen_w_per_kg": lambda: t.power_regen_w_per_kg,
                  "maf_w_per_kg": lambda: t.maf_w_per_kg,
                  "maf_regen_w_per_kg": lambda: t.maf_regen_w_per_kg,
                  "penalty_w_per_kg": lambda: t.penalty_w_per_kg}
        if quantity not in arrays:
            raise ValueError(f"quantity: {quantity!r} is not one of {TRIAL_QUANTITIES}")
        return arrays[quantity]()


def summary_values(cg: ConditionGrid, t: TrialResults) -> dict[str, object]:
    """Every :class:`DesignSummary` field but the fronts: mean ± SD over trials
    (:mod:`exopareto.calculator.stats`) of ``t`` and of the stored figures of ``cg``."""
    m, sd = stats.nanmean, stats.nansd
    red = cg.q["metabolic_reduction_pct"]
    n = cg.n_configs
    return dict(
        condition=[cg.condition] * n, device=cg.devices.astype(str).tolist(),
        label=cg.labels.astype(str).tolist(), hip_limit_nm=cg.hip_limit_nm,
        knee_limit_nm=cg.knee_limit_nm, is_ideal=cg.is_ideal,
        n_trials=stats.count_finite(red).astype(np.int64),
        metabolic_w_per_kg_mean=m(cg.q["metabolic_w_per_kg"]), metabolic_w_per_kg_sd=sd(cg.q["metabolic_w_per_kg"]),
        reduction_pct_mean=m(red), reduction_pct_sd=sd(red),
        penalty_w_per_kg_mean=m(t.penalty_w_per_kg), penalty_w_per_kg_sd=sd(t.penalty_w_per_kg),
        penalty_waist_w_per_kg=m(t.penalty_waist_w_per_kg), penalty_thigh_w_per_kg=m(t.penalty_thigh_w_per_kg),
        penalty_shank_w_per_kg=m(t.penalty_shank_w_per_kg),
        reduction_penalised_pct_mean=m(t.reduction_penalised_pct),
        reduction_penalised_pct_sd=sd(t.reduction_penalised_pct),
        hip_power_w_per_kg_mean=m(cg.hip_abs), hip_power_w_per_kg_sd=sd(cg.hip_abs),
        knee_power_w_per_kg_mean=m(cg.knee_abs), knee_power_w_per_kg_sd=sd(cg.knee_abs),
        power_w_per_kg_mean=m(cg.power), power_w_per_kg_sd=sd(cg.power),
        power_regen_w_per_kg_mean=m(t.power_regen_w_per_kg), power_regen_w_per_kg_sd=sd(t.power_regen_w_per_kg),
        neg_power_w_per_kg_mean=m(cg.neg), pos_power_w_per_kg_mean=m(cg.pos),
        max_pos_power_w_per_kg_mean=m(cg.max_pos),
        maf_w_per_kg=m(t.maf_w_per_kg), maf_w_per_kg_sd=sd(t.maf_w_per_kg),
        maf_regen_w_per_kg=m(t.maf_regen_w_per_kg), maf_regen_w_per_kg_sd=sd(t.maf_regen_w_per_kg),
        transmission_hip=m(t.transmission_hip), transmission_knee=m(t.transmission_knee),
        thigh_inertia_kg_m2=m(t.thigh_inertia_kg_m2), shank_inertia_kg_m2=m(t.shank_inertia_kg_m2),
        waist_mass_kg=t.waist_mass_kg, thigh_mass_kg=t.thigh_mass_kg, shank_mass_kg=t.shank_mass_kg)
