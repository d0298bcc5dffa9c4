"""OpenSim .sto/.mot import: parsing, a real-data round trip, synthetic checks, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from exopareto.datasets import DataError, bonab2021, opensim, smoothing

CURVES = ("hip_flexion_rad", "knee_angle_rad", "hip_flexion_speed_rad_s",
          "knee_angle_speed_rad_s", "hip_moment_nm", "knee_moment_nm")


@pytest.fixture(scope="module")
def real():
    """Trial 05/1 noload as loaded by bonab2021, with its raw columns (degrees, N·m)."""
    trials = bonab2021.load_trials()
    raw = bonab2021.load_raw()
    t = trials[0]
    assert t.key == ("05", 1, "noload")
    cols = {q: raw[("noload", j, k)][:, 0] for q, (j, k) in {
        "hip": ("hip", "angle"), "knee": ("knee", "angle"),
        "hip_m": ("hip", "moment"), "knee_m": ("knee", "moment")}.items()}
    return t, cols


def write_recording(tmp: Path, t, cols, *, start: float = 0.462, cycles: float = 2.5):
    """A longer recording: the real cycle tiled, beginning one cycle before ``start``, with
    extra coordinates and forces as OpenSim IK/ID files have them."""
    n = 999
    k = np.arange(int(cycles * n))
    time = start - t.cycle_duration_s + k / n * t.cycle_duration_s
    tile = lambda a: a[k % n]  # noqa: E731
    kin = {"pelvis_tilt": np.full(k.size, -5.0), "hip_flexion_r": tile(cols["hip"]),
           "hip_adduction_r": np.zeros(k.size), "knee_angle_r": tile(cols["knee"]),
           "ankle_angle_r": np.zeros(k.size), "hip_flexion_l": tile(np.roll(cols["hip"], 500)),
           "knee_angle_l": tile(np.roll(cols["knee"], 500))}
    mom = {"pelvis_tx_force": np.zeros(k.size), "hip_flexion_r_moment": tile(cols["hip_m"]),
           "knee_angle_r_moment": tile(cols["knee_m"]), "ankle_angle_r_moment": np.zeros(k.size),
           "hip_flexion_l_moment": tile(np.roll(cols["hip_m"], 500)),
           "knee_angle_l_moment": tile(np.roll(cols["knee_m"], 500))}
    ik = opensim.write_storage(tmp / "subject05_ik.mot", time, kin, in_degrees=True)
    idf = opensim.write_storage(tmp / "subject05_id.sto", time, mom, in_degrees=False)
    return ik, idf


def kwargs(**over):
    base = dict(start_s=0.462, end_s=0.462 + 1.152, subject_id="05", trial=1, condition="noload",
                body_mass_kg=112.43, toe_off_s=1.179)
    base.update(over)
    return base


# ---------------------------------------------------------------------------------------------
# parsing
# ---------------------------------------------------------------------------------------------

def test_read_storage_tabs_and_spaces(tmp_path):
    text_tab = ("walk_ik\nversion=1\nnRows=3\nnColumns=3\ninDegrees=yes\nendheader\n"
                "time\thip_flexion_r\tknee_angle_r\n0\t1.5\t2\n0.01\t1.6\t2.5\n0.02\t1.7\t3\n")
    (tmp_path / "a.mot").write_text(text_tab)
    text_sp = ("Coordinates\nversion=1\ninDegrees=no\nendheader\n"
               "   time     hip_flexion_r   knee_angle_r\n"
               "  0.0   0.1   0.2\n\n  0.01  0.11  0.21\n")
    (tmp_path / "b.sto").write_text(text_sp)
    a = opensim.read_storage(tmp_path / "a.mot")
    assert a.name == "walk_ik" and a.in_degrees is True and a.header["nRows"] == "3"
    assert a.labels == ("time", "hip_flexion_r", "knee_angle_r")
    np.testing.assert_allclose(a.column("knee_angle_r"), [2, 2.5, 3])
    assert a.first_data_line == 8 and a.line_of(2) == 10
    b = opensim.read_storage(tmp_path / "b.sto")
    assert b.in_degrees is False and b.data.shape == (2, 3)
    assert b.line_of(1) == 8                                          # blank line 7 skipped
    np.testing.assert_allclose(b.time, [0, 0.01])


def test_write_read_round_trip(tmp_path):
    t = np.linspace(0, 1, 11)
    p = opensim.write_storage(tmp_path / "x.sto", t, {"a_moment": t ** 2}, in_degrees=False)
    s = opensim.read_storage(p)
    assert s.in_degrees is False and s.labels == ("time", "a_moment")
    np.testing.assert_allclose(s.column("a_moment"), t ** 2, rtol=1e-9)


# ---------------------------------------------------------------------------------------------
# the real data round trip
# ---------------------------------------------------------------------------------------------

def test_round_trip_real_trial_raw_curves(tmp_path, real):
    """The raw 05/1 curves written as an IK .mot + ID .sto (tiled into a 2.5-cycle recording,
    with other coordinates around them) come back as the bonab2021 loader's trial."""
    t0, cols = real
    ik, idf = write_recording(tmp_path, t0, cols)
    t = opensim.trial_from_opensim(ik, idf, **kwargs(),
                                   shift_threshold=smoothing.DEFAULT_SHIFT_THRESHOLD)
    assert t.key == t0.key and t.body_mass_kg == 112.43 and t.n_frames == 999
    assert t.cycle_duration_s == pytest.approx(t0.cycle_duration_s)
    assert t.toe_off_pct == pytest.approx(t0.toe_off_pct) and not t.toe_off_estimated
    np.testing.assert_allclose(t.gait_pct, t0.gait_pct)
    tol = {"hip_flexion_rad": 1e-3, "knee_angle_rad": 1e-3, "hip_flexion_speed_rad_s": 0.02,
           "knee_angle_speed_rad_s": 0.02, "hip_moment_nm": 1.5, "knee_moment_nm": 1.5}
    for name in CURVES:
        np.testing.assert_allclose(getattr(t, name), getattr(t0, name), atol=tol[name],
                                   err_msg=name)
    assert any("level shift" in n for n in t.notes)
    assert "subject05_ik.mot" in t.source and "subject05_id.sto" in t.source


def test_round_trip_real_trial_smoothed(tmp_path, real):
    """The loader's smoothed curves exported as one cycle and re-imported: identical."""
    t0, _ = real
    n = t0.n_frames
    time = 2.0 + np.arange(n + 1) / n * t0.cycle_duration_s
    close = lambda a: np.append(a, a[0])  # noqa: E731 - the end point is the next heel strike
    ik = opensim.write_storage(tmp_path / "c.mot", time, {
        "hip_flexion_l": close(np.rad2deg(t0.hip_flexion_rad)),
        "knee_angle_l": close(np.rad2deg(t0.knee_angle_rad))}, in_degrees=True)
    idf = opensim.write_storage(tmp_path / "c.sto", time, {
        "hip_flexion_l_moment": close(t0.hip_moment_nm),
        "knee_angle_l_moment": close(t0.knee_moment_nm)}, in_degrees=False)
    t = opensim.trial_from_opensim(ik, idf, **kwargs(start_s=2.0, end_s=time[-1], toe_off_s=None,
                                                     toe_off_pct=t0.toe_off_pct), side="l")
    assert t.primary_leg == "left" and t.toe_off_pct == t0.toe_off_pct
    tol = {"hip_flexion_rad": 1e-4, "knee_angle_rad": 1e-4, "hip_flexion_speed_rad_s": 2e-3,
           "knee_angle_speed_rad_s": 2e-3, "hip_moment_nm": 0.02, "knee_moment_nm": 0.02}
    for name in CURVES:
        np.testing.assert_allclose(getattr(t, name), getattr(t0, name), atol=tol[name],
                                   err_msg=name)
    # and resampled
    t100 = opensim.trial_from_opensim(ik, idf, **kwargs(start_s=2.0, end_s=time[-1],
                                                        toe_off_s=None, toe_off_pct=62.0),
                                      side="l", n_frames=100)
    assert t100.n_frames == 100 and t100.gait_pct[50] == pytest.approx(50.0)


def test_radians_in_file(tmp_path, real):
    t0, cols = real
    n = 999
    time = np.arange(n + 1) / n * t0.cycle_duration_s
    close = lambda a: np.append(a, a[0])  # noqa: E731
    ik = opensim.write_storage(tmp_path / "r.sto", time, {
        "hip_flexion_r": close(t0.hip_flexion_rad), "knee_angle_r": close(t0.knee_angle_rad)},
        in_degrees=False)
    idf = opensim.write_storage(tmp_path / "m.sto", time, {
        "hip_flexion_r_moment": close(t0.hip_moment_nm),
        "knee_angle_r_moment": close(t0.knee_moment_nm)}, in_degrees=False)
    t = opensim.trial_from_opensim(ik, idf, **kwargs(start_s=0.0, end_s=time[-1], toe_off_s=0.7))
    np.testing.assert_allclose(t.knee_angle_rad, t0.knee_angle_rad, atol=1e-4)
    assert t.toe_off_pct == pytest.approx(0.7 / t0.cycle_duration_s * 100)
    # no inDegrees line: inferred from magnitude (radians here), noted
    text = (tmp_path / "r.sto").read_text().replace("inDegrees=no\n", "")
    (tmp_path / "r2.sto").write_text(text)
    t2 = opensim.trial_from_opensim(tmp_path / "r2.sto", idf,
                                    **kwargs(start_s=0.0, end_s=time[-1], toe_off_s=0.7))
    np.testing.assert_allclose(t2.knee_angle_rad, t0.knee_angle_rad, atol=1e-4)
    assert any("no inDegrees header; assumed radians" in n for n in t2.notes)


# ---------------------------------------------------------------------------------------------
# synthetic: analytic velocities, drift, toe-off estimate
# ---------------------------------------------------------------------------------------------

def synthetic(tmp_path, *, drift=0.0, dt=0.01, period=1.1):
    time = np.arange(0.0, 3.0 + dt / 2, dt)
    w = 2 * np.pi / period
    hip = 15 + 25 * np.cos(w * time) + drift * time
    knee = 30 - 28 * np.cos(w * time - 1.0) + 8 * np.sin(2 * w * time)
    ik = opensim.write_storage(tmp_path / "s.mot", time, {"hip_flexion_r": hip,
                                                           "knee_angle_r": knee}, in_degrees=True)
    idf = opensim.write_storage(tmp_path / "s.sto", time, {
        "hip_flexion_r_moment": 40 * np.sin(w * time), "knee_angle_r_moment": 20 * np.cos(w * time)},
        in_degrees=False)
    return ik, idf, w


def test_synthetic_analytic_velocity(tmp_path):
    ik, idf, w = synthetic(tmp_path)
    start = 0.3
    t = opensim.trial_from_opensim(ik, idf, **kwargs(start_s=start, end_s=start + 2 * np.pi / w,
                                                     toe_off_s=1.0, condition="loaded"))
    time = start + t.time_s
    np.testing.assert_allclose(np.rad2deg(t.hip_flexion_rad), 15 + 25 * np.cos(w * time), atol=0.02)
    np.testing.assert_allclose(t.hip_flexion_speed_rad_s, np.deg2rad(-25 * w * np.sin(w * time)),
                               atol=0.01)
    knee_rate = 28 * w * np.sin(w * time - 1.0) + 16 * w * np.cos(2 * w * time)
    np.testing.assert_allclose(t.knee_angle_speed_rad_s, np.deg2rad(knee_rate), atol=0.01)
    np.testing.assert_allclose(t.hip_moment_nm, 40 * np.sin(w * time), atol=0.02)
    assert t.toe_off_pct == pytest.approx((1.0 - start) * w / (2 * np.pi) * 100)


def test_drift_removed_and_noted(tmp_path):
    ik, idf, w = synthetic(tmp_path, drift=2.0)                       # 2°/s drift in hip angle
    period = 2 * np.pi / w
    t = opensim.trial_from_opensim(ik, idf, **kwargs(start_s=0.0, end_s=period, toe_off_s=0.7))
    note = next(n for n in t.notes if n.startswith("hip_flexion_r: end − start mismatch"))
    assert "+2.2°" in note
    # periodic result: no ringing at heel strike, velocity without the drift's constant part
    np.testing.assert_allclose(t.hip_flexion_speed_rad_s,
                               np.deg2rad(-25 * w * np.sin(w * t.time_s)), atol=0.01)


def test_toe_off_estimated_without_events(tmp_path, real):
    t0, cols = real
    ik, idf = write_recording(tmp_path, t0, cols)
    t = opensim.trial_from_opensim(ik, idf, **kwargs(toe_off_s=None))
    assert t.toe_off_estimated
    assert abs(t.toe_off_pct - t0.toe_off_pct) < 3.5
    assert any("toe-off estimated" in n for n in t.notes)


# ---------------------------------------------------------------------------------------------
# errors: file, column and row named
# ---------------------------------------------------------------------------------------------

def err(ik, idf, **over) -> str:
    with pytest.raises(DataError) as exc:
        opensim.trial_from_opensim(ik, idf, **kwargs(**over))
    return str(exc.value)


def test_errors(tmp_path, real):
    t0, cols = real
    ik, idf = write_recording(tmp_path, t0, cols)
    lines = ik.read_text().splitlines()
    hdr = lines.index("endheader")
    labels = lines[hdr + 1].split("\t")
    knee_col = labels.index("knee_angle_r")

    assert "file not found" in err(tmp_path / "nope.mot", idf)

    bad = tmp_path / "noheader.mot"
    bad.write_text("\n".join(lines[hdr + 1:]) + "\n")
    assert "no 'endheader'" in err(bad, idf)

    bad = tmp_path / "nocol.mot"
    bad.write_text("\n".join(lines).replace("knee_angle_r\t", "knee_angle_x\t") + "\n")
    msg = err(bad, idf)
    assert "nocol.mot" in msg and "field knee_angle_r" in msg and "column not found" in msg

    bad = tmp_path / "text.mot"
    mod = list(lines)
    cells = mod[hdr + 101].split("\t")
    cells[knee_col] = "oops"
    mod[hdr + 101] = "\t".join(cells)
    bad.write_text("\n".join(mod) + "\n")
    msg = err(bad, idf)
    assert "text.mot" in msg and "field knee_angle_r" in msg and f"row {hdr + 102}" in msg
    assert "'oops'" in msg

    bad = tmp_path / "nan.mot"
    cells[knee_col] = "nan"
    mod[hdr + 101] = "\t".join(cells)
    bad.write_text("\n".join(mod) + "\n")
    assert f"row {hdr + 102}" in err(bad, idf) and "finite" in err(bad, idf)

    bad = tmp_path / "short.mot"
    mod = list(lines)
    mod[hdr + 50] = "\t".join(mod[hdr + 50].split("\t")[:-1])
    bad.write_text("\n".join(mod) + "\n")
    msg = err(bad, idf)
    assert f"row {hdr + 51}" in msg and "expected 8 values" in msg

    bad = tmp_path / "time.mot"
    mod = list(lines)
    mod[hdr + 30], mod[hdr + 31] = mod[hdr + 31], mod[hdr + 30]
    bad.write_text("\n".join(mod) + "\n")
    msg = err(bad, idf)
    assert "field time" in msg and f"row {hdr + 32}" in msg and "increase" in msg

    # a bad angle outside the cycle [start_s, end_s] does not matter; inside it does
    bad = tmp_path / "angle.mot"
    mod = list(lines)
    cells = mod[hdr + 600].split("\t")
    cells[knee_col] = "300"
    mod[hdr + 600] = "\t".join(cells)
    bad.write_text("\n".join(mod) + "\n")
    opensim.trial_from_opensim(bad, idf, **kwargs())
    cells = mod[hdr + 1500].split("\t")
    cells[knee_col] = "300"
    mod[hdr + 1500] = "\t".join(cells)
    bad.write_text("\n".join(mod) + "\n")
    msg = err(bad, idf)
    assert "angle.mot" in msg and "field knee_angle_r" in msg and f"row {hdr + 1501}" in msg
    assert "physiological range" in msg and "300" in msg

    bad = tmp_path / "rad.mot"                     # degrees values but header says radians
    bad.write_text(ik.read_text().replace("inDegrees=yes", "inDegrees=no"))
    assert "physiological range" in err(bad, idf)

    bad = tmp_path / "nrows.mot"
    bad.write_text(ik.read_text().replace("nRows=", "nRows=1"))
    assert "field nRows" in err(bad, idf)

    msg = err(ik, idf, start_s=-5.0)
    assert "outside the file's time range" in msg and "field time" in msg
    assert "subject05_ik.mot" in msg
    assert "body mass" in err(ik, idf, body_mass_kg=-1)
    assert "unknown condition" in err(ik, idf, condition="uphill")
    assert "end_s" in err(ik, idf, end_s=0.1)
    with pytest.raises(ValueError, match="not both"):
        opensim.trial_from_opensim(ik, idf, **kwargs(toe_off_pct=60.0))
    msg = err(ik, tmp_path / "missing.sto")
    assert "missing.sto" in msg


def test_moment_errors(tmp_path, real):
    t0, cols = real
    ik, idf = write_recording(tmp_path, t0, cols)
    bad = tmp_path / "id_nocol.sto"
    bad.write_text(idf.read_text().replace("knee_angle_r_moment", "knee_angle_r_force"))
    msg = err(ik, bad)
    assert "id_nocol.sto" in msg and "field knee_angle_r_moment" in msg
    lines = idf.read_text().splitlines()
    hdr = lines.index("endheader")
    col = lines[hdr + 1].split("\t").index("hip_flexion_r_moment")
    cells = lines[hdr + 1200].split("\t")
    cells[col] = "-85000"
    lines[hdr + 1200] = "\t".join(cells)
    bad = tmp_path / "id_big.sto"
    bad.write_text("\n".join(lines) + "\n")
    msg = err(ik, bad)
    assert "field hip_flexion_r_moment" in msg and f"row {hdr + 1201}" in msg


def test_estimate_toe_off_from_knee_calibration():
    """The generic knee-velocity estimator, checked on the 36 trials with usable events."""
    errors = []
    for t in bonab2021.load_trials():
        if t.toe_off_estimated:
            continue
        errors.append(opensim.estimate_toe_off_from_knee(t.knee_angle_speed_rad_s, t.gait_pct)
                      - t.toe_off_pct)
    errors = np.asarray(errors)
    assert abs(errors.mean()) < 0.1
    assert math.sqrt(np.mean(errors ** 2)) < 1.6 and np.abs(errors).max() < 3.5
