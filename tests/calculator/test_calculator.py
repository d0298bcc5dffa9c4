"""Design calculator: formulas against hand-computed cases, limiting cases, and the real
reference grid (imported into a temporary store from the bonab2021 files where they lie).
Synthetic grids/stores built inside a test are marked as such."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from exopareto.calculator import browning, chain, compare, maf, pareto, phases, power, profiles, results, stats
from exopareto.calculator import grid as cgrid
from exopareto.calculator.settings import Settings
from exopareto.datasets.bonab2021 import default_data_dir

GRID_CSV = Path(default_data_dir()) / "reference" / "grid.csv"
needs_ref = pytest.mark.skipif(not GRID_CSV.exists(), reason="bonab2021 reference data not available")


@pytest.fixture(scope="module")
def ref_grid(reference_db) -> cgrid.Grid:
    return cgrid.load_grid(reference_db, "reference")


# ---------------------------------------------------------------- settings
def test_settings_validate_names_field():
    assert Settings().validate() is not None
    for kw, field in [({"regen_efficiency": 0.7}, "regen_efficiency"), ({"motor_mass_kg": -1.0}, "motor_mass_kg"),
                      ({"placement": "bi"}, "placement"), ({"condition": "running"}, "condition"),
                      ({"transmission_ratio_hip": 0.0}, "transmission_ratio_hip"),
                      ({"thigh_length_m": float("nan")}, "thigh_length_m"),
                      ({"bi_waist_mass_kg": -0.1}, "bi_waist_mass_kg")]:
        with pytest.raises(ValueError, match=field):
            Settings().replace(**kw)


def test_motor_mass_goes_to_the_units_segments():
    s = Settings(motor_mass_kg=0.5)
    bi = s.device_masses("bi")
    assert bi.waist_mass_kg == pytest.approx(4.5 + 1.0) and bi.thigh_mass_kg == 1.0
    mk = s.device_masses("mono")
    assert mk.waist_mass_kg == pytest.approx(3.5) and mk.thigh_mass_kg == pytest.approx(3.0)
    ms = s.replace(placement="mono_shank").device_masses("mono")
    assert ms.shank_mass_kg == pytest.approx(2.9)


# ---------------------------------------------------------------- formulas, hand-computed
def test_browning_hand_computed():
    # thigh: m = 2 kg, I = 0.252 kg·m² (I_ratio 1.1), MC_u = 4 W/kg
    verb = browning.delta_mc_thigh_w_per_kg(2.0, 0.252, 4.0, 2.52, "verbatim")
    assert verb == pytest.approx(0.075 * 2 + ((-0.74 + 1.81 * 1.1) * 4 - 4))  # = 0.15 + 1.004
    assert verb == pytest.approx(1.154)
    anch = browning.delta_mc_thigh_w_per_kg(2.0, 0.252, 4.0, 2.52, "anchored")
    assert anch == pytest.approx(0.15 + 1.81 * 0.1 * 4)
    sh = browning.delta_mc_shank_w_per_kg(1.0, 0.504, 5.0, 2.52, "verbatim")
    assert sh == pytest.approx(0.076 + ((0.63749 + 0.40916 * 1.2) * 5 - 5))
    assert browning.delta_mc_waist_w_per_kg(9.0) == pytest.approx(0.405)
    assert browning.segment_inertia_about_hip_kg_m2(5.06e-4, 35.0, 2.5, 0.3) == pytest.approx(
        5.06e-4 * 1225 + 2.5 * 0.09)


def test_browning_zero_mass_and_inertia_costs_nothing_when_anchored():
    assert browning.delta_mc_thigh_w_per_kg(0, 0, 5.0, variant="anchored") == 0
    assert browning.delta_mc_shank_w_per_kg(0, 0, 5.0, variant="anchored") == 0
    # the verbatim regression keeps its intercept: 0.07 and 0.04665 of MC_u
    assert browning.delta_mc_thigh_w_per_kg(0, 0, 5.0, variant="verbatim") == pytest.approx(0.35)
    assert browning.delta_mc_shank_w_per_kg(0, 0, 5.0, variant="verbatim") == pytest.approx(0.04665 * 5)


def test_power_and_transmission_hand_computed():
    assert power.power_with_regeneration_w_per_kg(2.0, 0.5, 0.4) == pytest.approx(1.8)
    assert power.power_with_regeneration_w_per_kg(2.0, 0.5, 0.0) == pytest.approx(2.0)
    assert power.auto_transmission_ratio(50.0, 2.0) == 25.0
    assert power.reflected_inertia_kg_m2(5.06e-4, 25.0) == pytest.approx(0.31625)
    assert power.pos_power_w_per_kg(np.nan, 2.0, 0.5) == pytest.approx(1.5)


def test_maf_hand_computed_and_regeneration():
    carry = maf.carrying_cost_w_per_kg({"waist": 9.0, "thigh": 2.0, "shank": 1.8},
                                       {"thigh": 0.5, "shank": 0.6}, 80.0)
    assert carry == pytest.approx((3.3 * 9 + 5.6 * 2 + 5.6 * 1.8 + 125.07 * 0.5 + 27.78 * 0.6) / 80)
    # non-dissipating design (p+ ≥ p-): MAF = p+/η_m − carry; regeneration leaves it unchanged
    assert maf.maf_w_per_kg(1.0, 0.4, carry) == pytest.approx(1.0 / 0.41 - carry)
    assert maf.maf_w_per_kg(1.0, 0.4, carry, eta=0.65) == pytest.approx(maf.maf_w_per_kg(1.0, 0.4, carry))
    # dissipating design (p- > p+): p_dis = p- − p+ lowers the MAF (Mooney et al. 2014);
    # regeneration recovers a fraction η of it, (1 − η)·p_dis, so the MAF rises with η
    assert maf.maf_w_per_kg(0.3, 0.8, 0.0) == pytest.approx((0.3 - 0.5) / 0.41)
    vals = [float(maf.maf_w_per_kg(0.3, 0.8, carry, eta=e)) for e in (0.0, 0.2, 0.4, 0.65)]
    assert all(b > a for a, b in zip(vals, vals[1:]))
    assert vals[-1] == pytest.approx((0.3 - 0.35 * 0.5) / 0.41 - carry)
    assert math.isnan(float(maf.maf_w_per_kg(np.nan, 0.3, carry)))


def test_stats_nan_aware():
    x = np.array([[1.0, 2.0, 3.0, np.nan], [np.nan] * 4])
    assert stats.nanmean(x)[0] == pytest.approx(2.0) and np.isnan(stats.nanmean(x)[1])
    assert stats.nansd(x)[0] == pytest.approx(1.0) and np.isnan(stats.nansd(x)[1])


def test_dominance_synthetic_points():
    # synthetic: c is dominated by b (higher reduction, lower power); ideal (d) excluded
    red = np.array([10.0, 20.0, 15.0, 99.0, np.nan])
    pw = np.array([1.0, 2.0, 2.5, 0.1, 1.0])
    fr = pareto.front_membership(red, pw, np.zeros(5), np.array([True, True, True, False, True]))
    assert fr == [True, True, False, None, None]


def test_dominance_by_sort_equals_the_pairwise_definition():
    """SYNTHETIC points (random, with ties in power and in reduction, NaNs and ineligible
    points): pareto.dominated (one sort) equals pareto.dominated_pairwise (the definition)."""
    from exopareto.calculator import pareto

    rng = np.random.default_rng(7)
    for n in (0, 1, 2, 5, 50, 400):
        for trial in range(20):
            r = np.round(rng.normal(0, 1, n), 1)          # rounded: many ties
            p = np.round(rng.uniform(0, 2, n), 1)
            r[rng.random(n) < 0.05] = np.nan
            p[rng.random(n) < 0.05] = np.nan
            eligible = rng.random(n) > 0.1
            assert np.array_equal(pareto.dominated(r, p, eligible), pareto.dominated_pairwise(r, p, eligible)), (n, trial)


def test_phases_perry_and_scaling():
    b = phases.phase_boundaries_pct(62.0)
    assert np.allclose(b, phases.PERRY_BOUNDARIES_PCT)
    b = phases.phase_boundaries_pct(65.0)
    assert b[4] == pytest.approx(65.0) and b[1] == pytest.approx(10 * 65 / 62)
    assert b[5] == pytest.approx(65 + 13 * 35 / 38) and b[-1] == pytest.approx(100.0)
    idx = phases.phase_index([0, 9.9, 10.6, 64.9, 65.0, 99.9, 100.0], 65.0)
    assert list(idx) == [0, 0, 1, 3, 4, 6, 6]
    with pytest.raises(ValueError, match="toe_off_pct"):
        phases.phase_boundaries_pct(120.0)


# ---------------------------------------------------------------- evaluate on a synthetic grid
def _synthetic_grid(n_trials=4) -> cgrid.Grid:
    """Synthetic two-config-per-device grid (made up here, not data)."""
    rows = []
    for t in range(n_trials):
        common = dict(subject_id=f"{t:02d}", trial=1, condition="noload", body_mass_kg=80.0, toe_off_pct=62.0)
        rows.append(dict(common, device="none", label="unassisted", metabolic_w_per_kg=5.0))
        for dev in ("mono", "bi"):
            rows.append(dict(common, device=dev, label="ideal", metabolic_w_per_kg=3.5, hip_abs_power_w_per_kg=2.0,
                             knee_abs_power_w_per_kg=1.0, hip_neg_power_w_per_kg=0.5, knee_neg_power_w_per_kg=0.6))
            rows.append(dict(common, device=dev, label="Aa", hip_limit_nm=70.0, knee_limit_nm=70.0,
                             metabolic_w_per_kg=4.0 + 0.01 * t, hip_abs_power_w_per_kg=1.5,
                             knee_abs_power_w_per_kg=0.5, hip_neg_power_w_per_kg=0.5, knee_neg_power_w_per_kg=0.2))
            rows.append(dict(common, device=dev, label="Ee", hip_limit_nm=30.0, knee_limit_nm=30.0,
                             metabolic_w_per_kg=4.5, hip_abs_power_w_per_kg=1.0,
                             knee_abs_power_w_per_kg=0.4, hip_neg_power_w_per_kg=0.1, knee_neg_power_w_per_kg=0.3))
            rows.append(dict(common, device=dev, label="Ec", hip_limit_nm=30.0, knee_limit_nm=50.0,
                             metabolic_w_per_kg=4.6, hip_abs_power_w_per_kg=1.2,   # dominated by Ee
                             knee_abs_power_w_per_kg=0.4, hip_neg_power_w_per_kg=0.1, knee_neg_power_w_per_kg=0.3))
    df = pl.DataFrame(rows, infer_schema_length=None)
    df = df.with_columns((100 * (5.0 - pl.col("metabolic_w_per_kg")) / 5.0).alias("metabolic_reduction_pct"))
    return cgrid.grid_from_frame(df)


def test_evaluate_hand_computed_row():
    g = _synthetic_grid()
    s = Settings.from_preset("consistent", regen_efficiency=0.5)   # two rotors, 0.40 m, anchored
    df = chain.evaluate(g, s)
    r = df.filter((pl.col("device") == "bi") & (pl.col("label") == "Ee")).row(0, named=True)
    assert r["n_trials"] == 4 and r["reduction_pct_mean"] == pytest.approx(10.0)
    assert r["power_w_per_kg_mean"] == pytest.approx(1.4)
    assert r["power_regen_w_per_kg_mean"] == pytest.approx(1.4 - 0.5 * 0.4)
    assert r["transmission_hip"] == pytest.approx(15.0) and r["transmission_knee"] == pytest.approx(15.0)
    i_thigh = 2 * (5.06e-4 * 15 ** 2 + 1.0 * 0.23 ** 2)
    i_shank = 2 * (5.06e-4 * 15 ** 2 + 0.9 * (0.18 + 0.40) ** 2)
    pen = (0.045 * 9.0 + 0.075 * 2.0 + 1.81 * (i_thigh / 2.52) * 5.0 + 0.076 * 1.8
           + 0.40916 * (i_shank / 2.52) * 5.0)
    assert r["penalty_w_per_kg_mean"] == pytest.approx(pen)
    assert r["reduction_penalised_pct_mean"] == pytest.approx(100 * (5.0 - 4.5 - pen) / 5.0)
    carry = (3.3 * 9.0 + 5.6 * 2.0 + 5.6 * 1.8 + 125.07 * i_thigh + 27.78 * i_shank) / 80.0
    assert r["maf_w_per_kg"] == pytest.approx((1.4 - 0.4) / 0.41 - carry)
    assert r["pos_power_w_per_kg_mean"] == pytest.approx(1.0)
    # ideal rows: included, never on a front; ratio from the fallback (largest limit, 70 N·m)
    ideal = df.filter(pl.col("label") == "ideal")
    assert ideal.height == 2 and ideal["front"].null_count() == 2
    assert ideal["transmission_hip"].to_list() == [35.0, 35.0]
    # dominated config never on the front
    assert df.filter(pl.col("label") == "Ec")["front_raw"].to_list() == [False, False]
    assert set(df.columns) >= set(results.COLUMNS)


def test_limiting_cases_synthetic():
    g = _synthetic_grid()
    zero = dict(rotor_inertia_kg_m2=0.0)
    for p in ("bi", "mono_knee"):
        for k in ("waist_mass_kg", "thigh_mass_kg", "shank_mass_kg"):
            zero[f"{p}_{k}"] = 0.0
    df = chain.evaluate(g, Settings.from_preset("consistent", **zero))   # anchored: no device → no cost
    assert np.allclose(df["penalty_w_per_kg_mean"].to_numpy(), 0.0)
    assert np.allclose(df["reduction_penalised_pct_mean"].to_numpy(), df["reduction_pct_mean"].to_numpy())
    d0 = chain.evaluate(g, Settings())
    assert np.allclose(d0["power_regen_w_per_kg_mean"].to_numpy(), d0["power_w_per_kg_mean"].to_numpy())
    prev = d0["power_regen_w_per_kg_mean"].to_numpy()
    for eta in (0.1, 0.3, 0.65):
        cur = chain.evaluate(g, Settings(regen_efficiency=eta))["power_regen_w_per_kg_mean"].to_numpy()
        assert np.all(cur <= prev + 1e-12)
        prev = cur


@needs_ref
def test_fixed_ratio_equal_to_derived_changes_nothing(ref_grid):
    s = Settings(condition="loaded")
    base = chain.evaluate(ref_grid, s)
    # Cb: hip 50, knee 60 N·m, T_m = 2 → N = 25, 30
    fixed = chain.evaluate(ref_grid, s.replace(transmission_ratio_hip=25.0, transmission_ratio_knee=30.0))
    a = base.filter((pl.col("label") == "Cb")).select("penalty_w_per_kg_mean", "maf_w_per_kg")
    b = fixed.filter((pl.col("label") == "Cb")).select("penalty_w_per_kg_mean", "maf_w_per_kg")
    assert a.equals(b)
    assert base.filter(pl.col("label") == "Cb")["transmission_knee"].to_list() == [30.0, 30.0]


@needs_ref
def test_evaluate_reference_grid(ref_grid):
    for cond in ("noload", "loaded"):
        df = chain.evaluate(ref_grid, Settings(condition=cond))
        assert df.height == 52 and set(df["device"]) == {"mono", "bi"}
        assert "unassisted" not in df["label"].to_list()
        ideal = df.filter(pl.col("label") == "ideal")
        assert ideal["n_trials"].to_list() == [21, 21]
        # reference ideal devices: loaded reductions ~20 %, noload larger (known inconsistency)
        assert ideal["reduction_pct_mean"].is_between(5, 45).all()
    loaded = chain.evaluate(ref_grid, Settings(condition="loaded"))
    mono_tl = loaded.filter((pl.col("device") == "mono") & ~pl.col("is_ideal"))
    # the mono loaded torque-limited power is missing in the source: null, not zero, no crash
    assert mono_tl["power_w_per_kg_mean"].null_count() == 25
    assert mono_tl["front"].null_count() == 25
    assert mono_tl["reduction_pct_mean"].null_count() == 0
    # not-run trials reduce n_trials (subject 10, loaded, trial 2)
    assert loaded.filter((pl.col("device") == "bi") & (pl.col("label") == "Aa"))["n_trials"][0] == 20
    bi_tl = loaded.filter((pl.col("device") == "bi") & ~pl.col("is_ideal"))
    assert bi_tl["front"].sum() >= 1 and bi_tl["front_raw"].sum() >= 3
    # torque limits cost reduction: the loosest limits reduce more than the tightest
    aa = bi_tl.filter(pl.col("label") == "Aa")["reduction_pct_mean"][0]
    ee = bi_tl.filter(pl.col("label") == "Ee")["reduction_pct_mean"][0]
    assert aa > ee
    # a design on front_all is on its device's front
    noload = chain.evaluate(ref_grid, Settings())
    on_all = noload.filter(pl.col("front_all") == True)  # noqa: E712
    assert on_all.height >= 1 and on_all["front"].all()


@needs_ref
def test_recompute_under_50_ms(ref_grid):
    rng = np.random.default_rng(0)
    times = []
    for _ in range(30):
        s = Settings(condition=str(rng.choice(["noload", "loaded"])), regen_efficiency=float(rng.uniform(0, 0.65)),
                     motor_peak_torque_nm=float(rng.uniform(1, 4)))
        t = time.perf_counter()
        chain.evaluate(ref_grid, s)
        times.append(time.perf_counter() - t)
    assert np.median(times) < 0.050


@needs_ref
def test_list_sources(reference_db):
    assert cgrid.list_sources(reference_db) == ["reference"]
    with pytest.raises(ValueError, match="source"):
        cgrid.load_grid(reference_db, "exopareto")


# ---------------------------------------------------------------- profiles
def _synthetic_profile_store(db: Path) -> None:
    """Build a small synthetic store (made-up sine profiles) through exopareto.store."""
    from exopareto.store import atomic_store, replace_source, upsert_trials

    g = np.arange(0.0, 101.0)
    sims, prof = [], []
    key = 0
    for subj, toe in (("01", 60.0), ("02", 64.0)):
        for dev, label, amp in (("mono", "Aa", 1.0), ("bi", "Ee", 0.5)):
            sims.append(dict(sim_key=key, subject_id=subj, trial=1, condition="noload", device=dev, label=label,
                             hip_limit_nm=70.0, knee_limit_nm=70.0, metabolic_w_per_kg=4.0, status="ok"))
            wave = np.sin(2 * np.pi * g / 100.0)
            for i, gp in enumerate(g):
                prof.append(dict(sim_key=key, gait_pct=gp, hip_torque_nm=10 * amp * wave[i],
                                 knee_torque_nm=5.0 * amp, hip_power_w=amp * wave[i], knee_power_w=0.0,
                                 hip_muscle_moment_nm=20.0 * wave[i], knee_muscle_moment_nm=-3.0))
            key += 1
    trials = pl.DataFrame(dict(subject_id=["01", "02"], trial=[1, 1], condition=["noload"] * 2,
                               body_mass_kg=[70.0, 80.0], toe_off_pct=[60.0, 64.0]))
    with atomic_store(db) as con:
        upsert_trials(con, trials)
        replace_source(con, "exopareto", pl.DataFrame(sims), profiles=pl.DataFrame(prof))


def test_profiles_compare_synthetic_store(tmp_path):
    db = tmp_path / "synthetic.duckdb"
    _synthetic_profile_store(db)
    a = profiles.load_profiles(db, "exopareto", "noload", "mono", "Aa")
    assert a.height == 202 and a["toe_off_pct"].drop_nulls().len() == 202
    res = profiles.compare_profiles(db, "exopareto", "noload", ("mono", "Aa"), ("bi", "Ee"))
    assert res.available and res.n_trials == 2
    whole = res.rmse.filter((pl.col("quantity") == "knee_torque_nm") & (pl.col("phase") == "whole_cycle"))
    assert whole["rmse_mean"][0] == pytest.approx(2.5)        # constant 5 vs 2.5 N·m
    hip = res.rmse.filter((pl.col("quantity") == "hip_torque_nm") & (pl.col("phase") == "whole_cycle"))
    assert hip["rmse_mean"][0] == pytest.approx(5.0 / math.sqrt(2), rel=1e-6)  # RMS of 5·sin
    mm = res.rmse.filter(pl.col("quantity") == "hip_muscle_moment_nm")
    assert np.allclose(mm["rmse_mean"].to_numpy(), 0.0)       # identical muscle moments
    assert set(res.rmse["phase"]) == {"whole_cycle", *phases.PHASES}
    ptp = res.peak_to_peak.filter(pl.col("quantity") == "hip_torque_nm").row(0, named=True)
    assert ptp["ptp_a_mean"] == pytest.approx(20.0, rel=1e-3) and ptp["ptp_diff_mean"] == pytest.approx(-10.0, rel=1e-3)


@needs_ref
def test_profiles_absent_in_reference(reference_db, ref_grid):
    assert not ref_grid.has_profiles
    assert profiles.load_profiles(reference_db, "reference", "noload", "mono", "Cb").height == 0
    res = profiles.compare_profiles(reference_db, "reference", "noload", ("mono", "Cb"), ("bi", "Ec"))
    assert not res.available and profiles.NO_PROFILES in res.message


def test_calculator_does_not_import_textual():
    import subprocess
    import sys

    code = ("import sys, exopareto.calculator.grid, exopareto.calculator.chain, exopareto.calculator.compare, "
            "exopareto.calculator.parameters, exopareto.calculator.report, exopareto.calculator.profiles; "
            "sys.exit(1 if 'textual' in sys.modules else 0)")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_ideal_ratio_from_trial_peak_torque_synthetic():
    g = _synthetic_grid(n_trials=2)
    cg = g.conditions["noload"]
    i = cg.index("mono", "ideal")
    cg.q["hip_peak_torque_nm"][i] = [40.0, 60.0]     # synthetic peak torques of the two trials
    n_hip, n_knee = chain.transmission_ratios(cg, Settings())
    assert list(n_hip[i]) == [20.0, 30.0]
    assert list(n_knee[i]) == [35.0, 35.0]           # no peak torque: largest knee limit 70 N·m
    assert list(n_hip[cg.index("mono", "Ec")]) == [15.0, 15.0]


@needs_ref
def test_maf_regeneration_on_reference_trials(ref_grid):
    cg = ref_grid.conditions["noload"]
    a = chain.evaluate_arrays(cg, Settings(regen_efficiency=0.65))
    ok = np.isfinite(a.maf_w_per_kg) & np.isfinite(a.maf_regen_w_per_kg)
    dissipating = ok & (cg.neg > cg.pos)
    assert np.all(a.maf_regen_w_per_kg[ok] >= a.maf_w_per_kg[ok] - 1e-12)
    assert np.allclose(a.maf_regen_w_per_kg[ok & ~dissipating], a.maf_w_per_kg[ok & ~dissipating])
    assert dissipating.any() and np.all(a.maf_regen_w_per_kg[dissipating] > a.maf_w_per_kg[dissipating])


@needs_ref
def test_design_difference_repeated_measures(ref_grid):
    r = compare.design_difference(chain.run_model(ref_grid, Settings(condition="loaded")), ("bi", "Ee"), ("bi", "Aa"))
    assert r.n_subjects == 7 and r.diff_mean > 0 and r.t > 0 and r.p < 0.01
    with pytest.raises(ValueError, match="quantity"):
        compare.design_difference(chain.run_model(ref_grid, Settings()), ("bi", "Ee"), ("bi", "Aa"), "speed")


@needs_ref
def test_front_raw_matches_store_view(reference_db, ref_grid):
    import duckdb

    con = duckdb.connect(str(reference_db), read_only=True)
    try:
        view = {(c, d, l): bool(f) for c, d, l, f in con.execute(
            "SELECT condition, device, label, on_front FROM v_pareto_default WHERE source = 'reference'").fetchall()}
    finally:
        con.close()
    ours = {}
    for cond in ("noload", "loaded"):
        # plain means (v_pareto_default averages every trial; the study preset drops Tukey outliers)
        df = chain.evaluate(ref_grid, Settings(condition=cond, outlier_filter="none")).filter(
            pl.col("front_raw").is_not_null())
        ours.update({(cond, d, l): f for d, l, f in df.select("device", "label", "front_raw").iter_rows()})
    assert ours == view and len(ours) == 75   # mono loaded torque-limited power is missing: 25 left out


def test_mean_profile_over_trials():
    """Synthetic two-trial profile frame made here: mean and sample SD per gait %."""
    import numpy as np
    import polars as pl

    from exopareto.calculator.profiles import mean_profile

    f = pl.DataFrame({"gait_pct": [0.0, 1.0, 0.0, 1.0], "trial": [1, 1, 2, 2], "hip_torque_nm": [1.0, 3.0, 3.0, 7.0]})
    pct, m, sd = mean_profile(f, "hip_torque_nm")
    assert pct.tolist() == [0.0, 1.0] and m.tolist() == [2.0, 5.0]
    assert np.allclose(sd, [np.sqrt(2.0), np.sqrt(8.0)])
    assert all(a.size == 0 for a in mean_profile(f.head(0), "hip_torque_nm"))


@needs_ref
def test_batched_statistics_equal_per_array_statistics_real_data(ref_grid):
    """``summary_values`` reduces the trial arrays in stacked batches (app latency); every mean
    and SD must be bit-for-bit the per-array statistic (``study.mean_sd`` after the Tukey filter
    on the torque-limited rows, or the plain ``stats`` functions without settings), on the real
    reference grid, and the frame must carry null (not NaN) where a value is missing."""
    from exopareto.calculator.study import mean_sd, tukey_filter

    variants = [Settings.from_preset("study"), Settings.from_preset("consistent"),
                Settings(condition="loaded", regen_efficiency=0.4, motor_mass_kg=0.6,
                         outlier_filter="none", sd_denominator="n-1"),
                Settings.from_preset("study").replace(condition="loaded", sd_denominator="n-1")]
    for s in variants:
        r = chain.run_model(ref_grid, s)
        cg, t, sm = r.grid, r.trials, r.summary
        ddof = 0 if s.sd_denominator == "n" else 1
        limited = (~cg.is_ideal)[:, None]

        def ref(x, tukey):
            x = np.asarray(x, float)
            if tukey and s.outlier_filter == "tukey":
                x = np.where(limited, tukey_filter(x), x)
            return mean_sd(x, ddof)
        filtered = {"reduction_pct": cg.q["metabolic_reduction_pct"], "penalty_w_per_kg": t.penalty_w_per_kg,
                    "reduction_penalised_pct": t.reduction_penalised_pct,
                    "reduction_unpowered_pct": t.reduction_unpowered_pct,
                    "efficiency_loss_pct": t.efficiency_loss_pct, "power_w_per_kg": cg.power,
                    "power_regen_w_per_kg": t.power_regen_w_per_kg}
        plain = {"metabolic_w_per_kg": cg.q["metabolic_w_per_kg"], "hip_power_w_per_kg": cg.hip_abs,
                 "knee_power_w_per_kg": cg.knee_abs}
        for tukey, group in ((True, filtered), (False, plain)):
            for name, x in group.items():
                mean, sd = ref(x, tukey)
                assert np.array_equal(getattr(sm, f"{name}_mean"), mean, equal_nan=True), (s, name)
                assert np.array_equal(getattr(sm, f"{name}_sd"), sd, equal_nan=True), (s, name)
        assert np.array_equal(sm.regen_improvement_pct_mean, ref(t.regen_improvement_pct, True)[0], equal_nan=True)
        for name, x in (("maf_w_per_kg", t.maf_w_per_kg), ("maf_regen_w_per_kg", t.maf_regen_w_per_kg)):
            mean, sd = ref(x, False)
            assert np.array_equal(getattr(sm, name), mean, equal_nan=True)
            assert np.array_equal(getattr(sm, f"{name}_sd"), sd, equal_nan=True)
        for name in ("transmission_hip", "transmission_knee", "thigh_inertia_kg_m2", "shank_inertia_kg_m2",
                     "penalty_waist_w_per_kg", "penalty_thigh_w_per_kg", "penalty_shank_w_per_kg"):
            assert np.array_equal(getattr(sm, name), ref(getattr(t, name), False)[0], equal_nan=True), name
        assert np.array_equal(sm.neg_power_w_per_kg_mean, ref(cg.neg, False)[0], equal_nan=True)
        frame = r.frame
        for name, dtype in frame.schema.items():
            if dtype == pl.Float64:
                values = np.asarray(getattr(sm, name), float)
                assert frame[name].is_nan().sum() == 0, name
                assert frame[name].null_count() == int(np.isnan(values).sum()), name
                assert np.array_equal(frame[name].to_numpy(), values, equal_nan=True), name
    # no settings: plain mean and sample SD over every trial
    v = results.summary_values(cg, t)
    red = cg.q["metabolic_reduction_pct"]
    assert np.array_equal(v["reduction_pct_mean"], stats.nanmean(red), equal_nan=True)
    assert np.array_equal(v["reduction_pct_sd"], stats.nansd(red), equal_nan=True)
    assert np.array_equal(v["maf_regen_w_per_kg_sd"], stats.nansd(t.maf_regen_w_per_kg), equal_nan=True)
    # the real grid has missing values (loaded mono torque-limited power): null in the frame
    assert r.frame["power_w_per_kg_mean"].null_count() > 0
