"""Physically impossible or mis-scaled input is refused with a clear error (issue 10, finding 3).

Every case starts from the REAL bonab2021 data (a copy of the CSVs, or a real trial written as
OpenSim files) and breaks one thing the way the fault campaign did: radians in a degree file,
moments divided by the body mass, impossible body masses, a 0.15 s cycle, a window of two cycles,
a NaN toe-off.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from exopareto.datasets import DataError, bonab2021, opensim, plausibility


@pytest.fixture(scope="module")
def real_trial(data_dir):
    return bonab2021.load_trials(data_dir)[0]


def _copy(data_dir, tmp_path):
    root = tmp_path / "bonab2021"
    (root / "raw").mkdir(parents=True)
    shutil.copy(data_dir / "trials.csv", root / "trials.csv")
    for f in (data_dir / "raw").glob("*.csv"):
        shutil.copy(f, root / "raw" / f.name)
    return root


def _scale_column(path, column: int, factor: float):
    lines = path.read_text().splitlines()
    out = []
    for ln in lines:
        cells = ln.split(",")
        try:
            cells[column] = repr(float(cells[column]) * factor)
        except ValueError:
            pass
        out.append(",".join(cells))
    path.write_text("\n".join(out) + "\n")


def _set_cell(path, row: int, column: str, value: str):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[row - 1].split(",")
    cells[header.index(column)] = value
    lines[row - 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_the_real_data_passes_every_check(data_dir):
    trials = bonab2021.load_trials(data_dir)
    assert len(trials) == 42
    for t in trials:
        assert plausibility.count_cycles(t.hip_flexion_rad) == 1


def test_radians_in_a_degree_csv_are_refused_naming_file_and_column(data_dir, tmp_path):
    root = _copy(data_dir, tmp_path)
    _scale_column(root / "raw" / "noload_knee_angle.csv", 4, math.pi / 180)
    with pytest.raises(DataError) as err:
        bonab2021.load_trials(root)
    msg = str(err.value)
    assert "noload_knee_angle.csv" in msg and "radians" in msg and "field" in msg


def test_moments_per_kg_given_as_n_m_are_refused(data_dir, tmp_path):
    root = _copy(data_dir, tmp_path)
    _scale_column(root / "raw" / "loaded_hip_moment.csv", 2, 1 / 80)
    with pytest.raises(DataError, match=r"loaded_hip_moment\.csv.*N·m per kg"):
        bonab2021.load_trials(root)


@pytest.mark.parametrize("mass", ["0.001", "1e308", "nan"])
def test_impossible_body_mass_is_refused(data_dir, tmp_path, mass):
    root = _copy(data_dir, tmp_path)
    for r in (2, 3, 4, 23, 24, 25):     # every row of subject 05 (the mass must agree)
        _set_cell(root / "trials.csv", r, "body_mass_kg", mass)
    with pytest.raises(DataError, match="trials.csv.*body_mass_kg.*row 2"):
        bonab2021.load_trial_table(root)


# ---- the OpenSim path, from a real trial ---------------------------------------------------------

def _write_opensim(tmp_path, t, *, cycles=3, angle_factor=1.0, in_degrees=True, moment_factor=1.0):
    """Write ``cycles`` repetitions of a real trial as .mot (degrees) and .sto (N·m)."""
    dur = t.cycle_duration_s
    n = t.n_frames
    time = np.arange(cycles * n + 1) * dur / n
    idx = np.arange(cycles * n + 1) % n
    hip = np.rad2deg(t.hip_flexion_rad)[idx] * angle_factor
    knee = np.rad2deg(t.knee_angle_rad)[idx] * angle_factor
    ik = opensim.write_storage(tmp_path / "ik.mot", time, {"hip_flexion_r": hip, "knee_angle_r": knee},
                               in_degrees=in_degrees)
    idf = opensim.write_storage(tmp_path / "id.sto", time, {
        "hip_flexion_r_moment": t.hip_moment_nm[idx] * moment_factor,
        "knee_angle_r_moment": t.knee_moment_nm[idx] * moment_factor}, in_degrees=False)
    return ik, idf, dur


def _kw(t, dur, **over):
    kw = dict(start_s=dur, end_s=2 * dur, subject_id="lab", trial=1, condition=t.condition,
              body_mass_kg=t.body_mass_kg, toe_off_s=dur * (1 + t.toe_off_pct / 100))
    kw.update(over)
    return kw


def test_real_trial_round_trips_through_opensim_files(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    t = opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur))
    np.testing.assert_allclose(t.hip_flexion_rad, real_trial.hip_flexion_rad, atol=2e-3)


def test_radians_in_a_mot_that_says_degrees(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial, angle_factor=math.pi / 180, in_degrees=True)
    with pytest.raises(DataError, match=r"ik\.mot.*hip_flexion_r.*radians"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur))


def test_degrees_in_a_mot_that_says_radians(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial, in_degrees=False)
    with pytest.raises(DataError, match=r"ik\.mot.*(inDegrees|degrees)"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur))


def test_moments_scaled_by_one_over_the_mass(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial, moment_factor=1 / real_trial.body_mass_kg)
    with pytest.raises(DataError, match=r"id\.sto.*moment.*N·m per kg"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur))


@pytest.mark.parametrize("mass", [0.001, 1e308, float("nan"), float("inf")])
def test_impossible_mass_for_opensim(tmp_path, real_trial, mass):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="body_mass_kg"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, body_mass_kg=mass))


def test_a_window_of_two_cycles_is_refused(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="2 oscillations"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, start_s=0.0, end_s=2 * dur,
                                                  toe_off_s=dur * real_trial.toe_off_pct / 100))


def test_a_window_of_half_a_cycle_is_refused(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="(not one gait cycle|does not end where it started)"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, end_s=1.5 * dur, toe_off_pct=61.0,
                                                  toe_off_s=None))


def test_a_cycle_of_0_15_s_is_refused(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="0.15 s is outside"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, end_s=dur + 0.15, toe_off_s=None,
                                                  toe_off_pct=61.0))


@pytest.mark.parametrize("toe", [float("nan"), float("inf")])
def test_a_non_finite_toe_off_is_refused(tmp_path, real_trial, toe):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="toe_off_s"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, toe_off_s=toe))


def test_a_toe_off_outside_walking_is_refused(tmp_path, real_trial):
    ik, idf, dur = _write_opensim(tmp_path, real_trial)
    with pytest.raises(DataError, match="toe_off_s"):
        opensim.trial_from_opensim(ik, idf, **_kw(real_trial, dur, toe_off_s=dur * 1.1))   # 10 %
