"""`solver build-db`: the whole grid on every trial, written atomically into the DuckDB store."""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import polars as pl

from exopareto import store
from exopareto.datasets import bonab2021
from exopareto.datasets.trial import Trial

from . import __version__, reactions
from .grid import Configuration, standard_grid
from .simulate import SolverOptions, TrialResults, muscle_parameters, profile_indices, simulate_trial

SOURCE = "exopareto"


@dataclass
class TrialFrames:
    """Store-ready rows of one trial (sim_key local to the trial, renumbered when merged)."""

    simulations: list[dict]
    profiles: dict[str, np.ndarray]
    activations: dict[str, np.ndarray]
    reaction_profiles: dict[str, np.ndarray] | None = None   #: wide, as table reaction_profiles
    reaction_peaks: dict[str, np.ndarray] | None = None      #: long, codes for joint/direction/phase


def reaction_columns(res: TrialResults, idx: np.ndarray, pct: np.ndarray) -> tuple[dict, dict]:
    """Reaction profile rows (at the profile frames ``idx``) and per-phase peak rows (over every
    solver frame) of a trial's results; joint/direction/phase as integer codes into
    reactions.JOINTS / DIRECTIONS / PEAK_PHASES."""
    c = len(res.configs)
    prof = {"sim_key": np.repeat(np.arange(c), idx.size), "gait_pct": np.tile(pct, c)}
    for j, joint in enumerate(reactions.JOINTS):
        for d, direction in enumerate(reactions.DIRECTIONS):
            prof[f"{joint}_{direction}_n"] = res.reaction_n[:, idx, j, d].ravel()
            prof[f"{joint}_{direction}_muscle_n"] = res.muscle_reaction_n[:, idx, j, d].ravel()
    pk = reactions.reaction_peaks(res.reaction_n, res.muscle_reaction_n, res.gait_pct, res.trial.toe_off_pct)
    nj, nd, nph = len(reactions.JOINTS), len(reactions.DIRECTIONS), len(reactions.PEAK_PHASES)
    grid = np.indices((c, nj, nd, nph)).reshape(4, -1)
    peaks = {"sim_key": grid[0], "joint_idx": grid[1], "direction_idx": grid[2], "phase_idx": grid[3],
             "peak_n": pk.peak_n.ravel(), "peak_signed_n": pk.signed_n.ravel(),
             "peak_gait_pct": pk.gait_pct.ravel(), "muscle_peak_n": pk.muscle_peak_n.ravel()}
    return prof, peaks


def results_to_frames(res: TrialResults, step_pct: float = 1.0) -> TrialFrames:
    """Sample a trial's results at the profile gait percents and flatten them into columns."""
    idx, pct = profile_indices(res.gait_pct, step_pct)
    c, p, m = len(res.configs), idx.size, len(res.muscles)
    key = np.repeat(np.arange(c), p)
    prof = {
        "sim_key": key,
        "gait_pct": np.tile(pct, c),
        "hip_torque_nm": res.torque_nm[:, idx, 0].ravel(),
        "knee_torque_nm": res.torque_nm[:, idx, 1].ravel(),
        "hip_speed_rad_s": res.speed_rad_s[:, idx, 0].ravel(),
        "knee_speed_rad_s": res.speed_rad_s[:, idx, 1].ravel(),
        "hip_power_w": res.power_w[:, idx, 0].ravel(),
        "knee_power_w": res.power_w[:, idx, 1].ravel(),
        "hip_joint_moment_nm": np.tile(res.joint_moment_nm[idx, 0], c),
        "knee_joint_moment_nm": np.tile(res.joint_moment_nm[idx, 1], c),
        "hip_muscle_moment_nm": res.muscle_moment_nm[:, idx, 0].ravel(),
        "knee_muscle_moment_nm": res.muscle_moment_nm[:, idx, 1].ravel(),
        "hip_reserve_nm": res.reserve_nm[:, idx, 0].ravel(),
        "knee_reserve_nm": res.reserve_nm[:, idx, 1].ravel(),
        "metabolic_w": res.whole_body_w[:, idx].ravel(),
    }
    # Unassisted: actuator columns are not applicable.
    none_rows = np.repeat(np.array([cfg.device == "none" for cfg in res.configs]), p)
    for col in ("hip_torque_nm", "knee_torque_nm", "hip_speed_rad_s", "knee_speed_rad_s",
                "hip_power_w", "knee_power_w"):
        prof[col] = np.where(none_rows, np.nan, prof[col])
    # activations (c, p, m) → long rows ordered sim, muscle, pct
    acts = {
        "sim_key": np.repeat(np.arange(c), m * p),
        "muscle_idx": np.tile(np.repeat(np.arange(m), p), c),
        "gait_pct": np.tile(pct, c * m),
        "activation": res.activation[:, idx, :].transpose(0, 2, 1).ravel(),
        "force_n": res.force_n[:, idx, :].transpose(0, 2, 1).ravel(),
        "metabolic_w": res.muscle_metabolic_w[:, idx, :].transpose(0, 2, 1).ravel(),
    }
    sims = [dict(s, sim_key=i) for i, s in enumerate(res.scalars)]
    rprof, rpeaks = reaction_columns(res, idx, pct) if res.reaction_n is not None else (None, None)
    return TrialFrames(sims, prof, acts, rprof, rpeaks)


def _run_one(args) -> TrialFrames:
    trial, configs, options = args
    return results_to_frames(simulate_trial(trial, configs, options), options.profile_step_pct)


def trials_frame(trials: Iterable[Trial]) -> pl.DataFrame:
    return pl.DataFrame([{
        "subject_id": t.subject_id, "trial": t.trial, "condition": t.condition,
        "body_mass_kg": t.body_mass_kg, "cycle_duration_s": t.cycle_duration_s,
        "toe_off_pct": t.toe_off_pct, "toe_off_estimated": t.toe_off_estimated,
        "primary_leg": t.primary_leg} for t in trials])


def run_grid(trials: list[Trial], configs: list[Configuration], options: SolverOptions, jobs: int = 1,
             progress: Callable[[int, int, Trial], None] | None = None) -> list[TrialFrames]:
    """Simulate every trial × configuration; ``progress(done, total, trial)`` after each trial."""
    work = [(t, configs, options) for t in trials]
    out: list[TrialFrames] = []
    if jobs <= 1:
        for i, w in enumerate(work):
            out.append(_run_one(w))
            if progress:
                progress(i + 1, len(work), w[0])
        return out
    import multiprocessing as mp

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        for i, frames in enumerate(pool.map(_run_one, work, chunksize=1)):
            out.append(frames)
            if progress:
                progress(i + 1, len(work), work[i][0])
    return out


def _codes_to_names(df: pl.DataFrame, column: str, names: tuple[str, ...]) -> pl.DataFrame:
    cat = pl.Series(column, list(names), dtype=pl.Utf8)
    return df.with_columns(cat.gather(df[f"{column}_idx"]).alias(column)).drop(f"{column}_idx")


def merge_reaction_frames(frames: list[TrialFrames]) -> tuple[pl.DataFrame | None, pl.DataFrame | None]:
    """The reaction_profiles and reaction_peaks frames of trials (sim_key renumbered as in
    :func:`merge_frames`), or (None, None) when the results carry no reactions."""
    if not frames or any(f.reaction_profiles is None for f in frames):
        return None, None
    profs, peaks, offset = [], [], 0
    for f in frames:
        profs.append({k: (v + offset if k == "sim_key" else v) for k, v in f.reaction_profiles.items()})
        peaks.append({k: (v + offset if k == "sim_key" else v) for k, v in f.reaction_peaks.items()})
        offset += len(f.simulations)
    prof_df = pl.DataFrame({k: np.concatenate([p[k] for p in profs]) for k in profs[0]})
    peak_df = pl.DataFrame({k: np.concatenate([p[k] for p in peaks]) for k in peaks[0]}).fill_nan(None)
    for col, names in (("joint", reactions.JOINTS), ("direction", reactions.DIRECTIONS),
                       ("phase", reactions.PEAK_PHASES)):
        peak_df = _codes_to_names(peak_df, col, names)
    return prof_df, peak_df


def merge_frames(frames: list[TrialFrames], muscles: tuple[str, ...]) -> tuple[pl.DataFrame, pl.DataFrame, pl.DataFrame]:
    sims, profs, acts = [], [], []
    offset = 0
    for f in frames:
        for s in f.simulations:
            sims.append(dict(s, sim_key=s["sim_key"] + offset))
        profs.append({k: (v + offset if k == "sim_key" else v) for k, v in f.profiles.items()})
        acts.append({k: (v + offset if k == "sim_key" else v) for k, v in f.activations.items()})
        offset += len(f.simulations)
    sims_df = pl.DataFrame(sims, infer_schema_length=None)
    prof_df = pl.DataFrame({k: np.concatenate([p[k] for p in profs]) for k in profs[0]}).fill_nan(None)
    act_cols = {k: np.concatenate([a[k] for a in acts]) for k in acts[0]}
    names = pl.Series("muscle", list(muscles), dtype=pl.Categorical)
    act_df = pl.DataFrame(act_cols).with_columns(
        names.gather(pl.Series(act_cols["muscle_idx"])).cast(pl.Utf8).alias("muscle")
    ).drop("muscle_idx")
    return sims_df, prof_df, act_df


def provenance(data_dir: Path, options: SolverOptions, configs: list[Configuration], checksum: str) -> dict:
    import mujoco

    try:
        from importlib.metadata import version as _v
        myo = _v("myo-sim")
    except Exception:  # noqa: BLE001
        myo = "unknown"
    return {
        "model_variant": options.variant,
        "solver_version": __version__,
        "solver_options": json.dumps(options.to_dict()),
        "data_source": str(data_dir),
        "data_checksum_sha256": checksum,
        "n_configurations_per_trial": str(len(configs)),
        "limits_nm": json.dumps(sorted({c.hip_limit_nm for c in configs if c.hip_limit_nm}, reverse=True)),
        "mujoco_version": mujoco.__version__,
        "myo_sim_version": myo,
        "python": platform.python_version(),
        "method": "per-frame assisted static optimisation (docs/solver.md#the-per-frame-problem), rigid tendon, dual Newton QP",
        "joint_reactions": (json.dumps({
            "method": "Newton's law on each joint's distal subtree; muscle forces along MuJoCo tendon paths",
            "grf": "estimated from a measured walking GRF normalised by body weight and stance time",
            "grf_template": _template_source(),
            "pelvis": "upright, constant velocity (no pelvis acceleration)",
            "body_weight": "body mass (without load) x 9.81 m/s^2"}) if options.joint_reactions else "off"),
    }


def _template_source() -> str:
    try:
        return reactions.default_template().source
    except Exception as exc:  # noqa: BLE001 - provenance only; the solve itself raised already
        return f"unavailable: {exc}"


def build_db(db_path: Path | str, data_dir: Path | str | None = None, *, extra_limits=None, jobs: int = 1,
             options: SolverOptions = SolverOptions(), progress=None, trial_filter=None) -> dict:
    """Run the grid and write it into ``db_path`` atomically. Returns a summary dict."""
    t0 = time.perf_counter()
    data_dir = Path(data_dir) if data_dir else bonab2021.default_data_dir()
    trials = bonab2021.load_trials(data_dir, n_frames=options.n_frames)
    if trial_filter:
        trials = [t for t in trials if trial_filter(t)]
    checksum = bonab2021.data_checksum(data_dir)
    configs = standard_grid(extra_limits)
    params = muscle_parameters(options.variant, options.specific_tension_pa)
    t_load = time.perf_counter() - t0
    frames = run_grid(trials, configs, options, jobs=jobs, progress=progress)
    t_solve = time.perf_counter() - t0 - t_load
    sims, prof, acts = merge_frames(frames, params.names)
    rprof, rpeaks = merge_reaction_frames(frames)
    muscles_df = pl.DataFrame({
        "muscle": list(params.names),
        "max_isometric_force_n": params.max_isometric_force_n,
        "optimal_fiber_length_m": params.optimal_fiber_length_m,
        "mass_fiber_length_m": params.mass_fiber_length_m,
        "mass_kg": params.mass_kg,
        "slow_twitch_fraction": params.slow_twitch_fraction,
        "crosses_hip": params.crosses_hip,
        "crosses_knee": params.crosses_knee,
    })
    with store.atomic_store(db_path, replacing_source=SOURCE) as con:
        store.upsert_trials(con, trials_frame(trials))
        n = store.replace_source(con, SOURCE, sims, prof, acts, muscles_df,
                                 provenance(data_dir, options, configs, checksum),
                                 reaction_profiles=rprof, reaction_peaks=rpeaks)
    total = time.perf_counter() - t0
    status = sims.group_by("status").len().sort("status")
    return {
        "db": str(db_path), "simulations": n, "trials": len(trials), "configurations_per_trial": len(configs),
        "frames_per_simulation": options.n_frames, "load_s": round(t_load, 3), "solve_s": round(t_solve, 3),
        "write_s": round(total - t_load - t_solve, 3), "total_s": round(total, 3),
        "status_counts": dict(zip(status["status"].to_list(), status["len"].to_list())),
    }


def default_jobs() -> int:
    return max(1, min(os.cpu_count() or 1, 2))


def progress_printer(stream=sys.stderr):
    """A progress callback: a rich bar on a terminal, plain lines otherwise."""
    if stream.isatty():
        try:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total} trials"),
                           TimeRemainingColumn(), transient=True)
            state = {"task": None}

            def cb(done, total, trial):
                if state["task"] is None:
                    bar.start()
                    state["task"] = bar.add_task("solving", total=total)
                bar.update(state["task"], completed=done,
                           description=f"{trial.subject_id}/{trial.trial} {trial.condition}")
                if done == total:
                    bar.stop()
            return cb
        except ImportError:
            pass

    def plain(done, total, trial):
        print(f"[{done}/{total}] trial {trial.subject_id}/{trial.trial} {trial.condition} done",
              file=stream, flush=True)
    return plain
