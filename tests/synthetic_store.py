"""Synthetic test stores for the app and calculator tests (a helper module, not a test file).

SYNTHETIC DATA: every number below is made up inside this file to exercise the app (a small grid
of 2 subjects × 2 trials × 2 conditions, unassisted + ideal + 5 torque-limited configurations per
device, with gait-cycle profiles). It is written with the real store API
(``exopareto.store.atomic_store`` + ``replace_source``), so the app reads it exactly as it reads a
store built by ``solver build-db``. The shapes are physically plausible (assistance lowers the
metabolic rate, more torque → more saving and more power, profiles are periodic, power = torque ×
speed) but they are not results of any simulation.
"""

from __future__ import annotations

import math
from pathlib import Path

import duckdb
import numpy as np
import polars as pl

from exopareto import store

#: Labels of the synthetic grid: hip letter A–E = 70…30 N·m, knee letter a–e = 70…30 N·m (as the
#: reference study's labels).
LIMIT_BY_LETTER_NM = {"a": 70.0, "b": 60.0, "c": 50.0, "d": 40.0, "e": 30.0}
LABELS = ("Aa", "Ac", "Cc", "Ce", "Ee")
SUBJECTS = {"05": 72.0, "06": 80.0}  # body mass, kg (synthetic)
TRIALS = (1, 2)
UNASSISTED_MR_W_PER_KG = {"noload": 3.6, "loaded": 5.2}  # synthetic gross metabolic rates
TOE_OFF_PCT = 61.0


def _limits(label: str) -> tuple[float | None, float | None]:
    if label in ("unassisted", "ideal"):
        return None, None
    return LIMIT_BY_LETTER_NM[label[0].lower()], LIMIT_BY_LETTER_NM[label[1]]


def _profile(device: str, label: str, trial_index: int) -> dict[str, np.ndarray]:
    """One-leg gait-cycle profile (101 points, periodic) of the synthetic device."""
    pct = np.arange(101, dtype=float)
    ph = 2 * math.pi * pct / 100.0
    hip_moment = 60.0 * np.sin(ph + 0.3) + 5.0 * trial_index
    knee_moment = 45.0 * np.sin(2 * ph) - 10.0 * np.cos(ph)
    hip_speed = 3.0 * np.cos(ph + 0.2)
    knee_speed = 5.0 * np.sin(2 * ph + 0.5)
    if device == "none":
        hip_tau = np.zeros_like(pct)
        knee_tau = np.zeros_like(pct)
    else:
        hl, kl = _limits(label)
        hip_tau = hip_moment.copy() if hl is None else np.clip(hip_moment, -hl, hl)
        knee_tau = knee_moment.copy() if kl is None else np.clip(knee_moment, -kl, kl)
        if device == "bi":  # the bi knee actuator sees the shank-vs-torso angle: other speed
            knee_speed = knee_speed - hip_speed
            hip_tau = hip_tau + knee_tau
    out = {
        "gait_pct": pct,
        "hip_torque_nm": hip_tau,
        "knee_torque_nm": knee_tau,
        "hip_speed_rad_s": hip_speed,
        "knee_speed_rad_s": knee_speed,
        "hip_power_w": hip_tau * hip_speed,
        "knee_power_w": knee_tau * knee_speed,
        "hip_joint_moment_nm": hip_moment,
        "knee_joint_moment_nm": knee_moment,
        "hip_muscle_moment_nm": hip_moment - (hip_tau if device == "mono" else hip_tau * 0.8),
        "knee_muscle_moment_nm": knee_moment - knee_tau,
        "hip_reserve_nm": np.zeros_like(pct),
        "knee_reserve_nm": np.zeros_like(pct),
        "metabolic_w": np.full_like(pct, 300.0),
    }
    for k in out:  # periodic: row 100 repeats row 0
        out[k][-1] = out[k][0] if k != "gait_pct" else 100.0
    return out


def synthetic_frames(with_profiles: bool = True, conditions: tuple[str, ...] = ("noload", "loaded"),
                     ) -> tuple[pl.DataFrame, pl.DataFrame, pl.DataFrame | None]:
    """(trials, simulations, profiles) frames of the synthetic grid (see module docstring)."""
    trials, sims, profs = [], [], []
    key = 0
    for condition in conditions:
        for s_i, (sid, mass) in enumerate(SUBJECTS.items()):
            for trial in TRIALS:
                t_i = s_i * len(TRIALS) + trial
                trials.append(dict(subject_id=sid, trial=trial, condition=condition, body_mass_kg=mass,
                                   cycle_duration_s=1.1, toe_off_pct=TOE_OFF_PCT + t_i * 0.5,
                                   toe_off_estimated=False, primary_leg="r"))
                mr_u = UNASSISTED_MR_W_PER_KG[condition] * (1 + 0.02 * t_i)
                configs = [("none", "unassisted")] + [(d, l) for d in ("mono", "bi") for l in ("ideal",) + LABELS]
                for device, label in configs:
                    key += 1
                    hl, kl = _limits(label)
                    p = _profile(device, label, t_i)
                    if device == "none":
                        frac = 0.0
                    elif label == "ideal":
                        frac = 0.40 if device == "mono" else 0.41
                    else:
                        frac = 0.30 * (hl + kl) / 140.0 + (0.02 if device == "bi" else 0.0)
                    row = dict(sim_key=key, subject_id=sid, trial=trial, condition=condition,
                               device=device, label=label, hip_limit_nm=hl, knee_limit_nm=kl,
                               metabolic_w_per_kg=mr_u * (1 - frac),
                               muscle_metabolic_w_per_kg=mr_u * (1 - frac) - 1.2,
                               status="ok", n_frames=101, n_frames_failed=0)
                    for j in ("hip", "knee"):
                        pw = p[f"{j}_power_w"][:-1]
                        row[f"{j}_abs_power_w_per_kg"] = 2 * float(np.mean(np.abs(pw))) / mass
                        row[f"{j}_pos_power_w_per_kg"] = 2 * float(np.mean(np.clip(pw, 0, None))) / mass
                        row[f"{j}_neg_power_w_per_kg"] = 2 * float(np.mean(np.clip(-pw, 0, None))) / mass
                        row[f"{j}_max_pos_power_w_per_kg"] = 2 * float(np.max(pw)) / mass
                        row[f"{j}_peak_torque_nm"] = float(np.max(np.abs(p[f"{j}_torque_nm"])))
                    row["reserve_rms_nm"] = 0.0
                    sims.append(row)
                    if with_profiles:
                        profs.append(pl.DataFrame(p).with_columns(pl.lit(key, pl.Int64).alias("sim_key")))
    return (pl.DataFrame(trials), pl.DataFrame(sims, infer_schema_length=None),
            pl.concat(profs) if profs else None)


def build_synthetic_store(db: Path, source: str = "exopareto", with_profiles: bool = True,
                          extra_sources: tuple[str, ...] = (),
                          conditions: tuple[str, ...] = ("noload", "loaded")) -> Path:
    """Write the synthetic grid into ``db`` with the real store API; returns ``db``."""
    trials, sims, profs = synthetic_frames(with_profiles, conditions)
    with store.atomic_store(db) as con:
        store.upsert_trials(con, trials)
        for src in (source,) + tuple(extra_sources):
            store.replace_source(con, src, sims, profiles=profs if src == source else None,
                                 provenance={"generator": "tests/synthetic_store.py (synthetic)"})
    return db
