"""OpenSim ``.sto`` / ``.mot`` import: bring your own lab's gait data.

A storage file is a header (``key=value`` lines such as ``inDegrees=yes``, ended by a line
``endheader``), one line of column labels (the first is ``time``), then one row of numbers per
sample, separated by tabs or spaces. Kinematics (inverse kinematics ``.mot``) hold coordinates by
name (``hip_flexion_r``, ``knee_angle_r``, …; degrees when ``inDegrees=yes``); inverse-dynamics
``.sto`` files hold generalized forces (``hip_flexion_r_moment``, ``knee_angle_r_moment``; N·m).

:func:`trial_from_opensim` cuts one gait cycle [start_s, end_s] out of both files, resamples it onto
the periodic gait-% grid and smooths it with the same low-pass Fourier fit as the bonab2021 loader
(:mod:`exopareto.datasets.smoothing`), deriving angular velocities analytically. Errors are
:class:`~exopareto.datasets.errors.DataError` naming the file, the column and the 1-based line.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import plausibility, smoothing
from .errors import DataError, read_text
from .trial import CONDITIONS, Trial

#: Physiological angle ranges (degrees) checked on import, as for bonab2021.
ANGLE_RANGE_DEG = {"hip_flexion": (-40.0, 80.0), "knee_angle": (-10.0, 120.0)}
MOMENT_ABS_MAX_NM = 1000.0
#: Plausible ankle angle (deg, dorsiflexion positive) of walking; catches degrees/radians mix-ups.
ANKLE_RANGE_DEG = (-45.0, 40.0)
#: Plausible frontal/transverse hip angles of walking (deg; adduction, internal rotation positive):
#: walking spans about ±15° (Rajagopal walk README §5 of the shared data; Perry & Burnfield 2010,
#: Gait Analysis, ch. 8), MyoLeg's joint ranges are −50…30° and −40…40°; the bounds catch
#: degrees/radians mix-ups and swapped columns.
FRONTAL_HIP_RANGE_DEG = {"hip_adduction": (-45.0, 45.0), "hip_rotation": (-45.0, 45.0)}
#: Toe-off ≈ phase of peak knee-flexion velocity + this offset (% cycle), when no event is given.
#: Calibrated on the 36 bonab2021 trials with usable events (noload +1.0 %, loaded +2.1 %, all
#: +1.5 %; leave-one-out RMS error 1.5 % of the cycle, max 3.3 %).
TOE_OFF_AFTER_PEAK_KNEE_VELOCITY_PCT = 1.5
#: Samples per cycle of the uniform grid the cut cycle is interpolated onto before fitting.
FIT_SAMPLES = 1000


@dataclass(frozen=True)
class Storage:
    """A parsed ``.sto``/``.mot`` file: ``labels`` (first is ``time``), ``data`` (n, len(labels))."""

    path: str
    name: str
    header: dict[str, str]
    labels: tuple[str, ...]
    data: np.ndarray
    first_data_line: int                 #: 1-based file line of the first data row
    in_degrees: bool | None = None       #: from ``inDegrees=yes/no``; None if absent
    lines: tuple[int, ...] = field(default=(), repr=False)  #: file line of every data row

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def has(self, label: str) -> bool:
        return label in self.labels

    def column(self, label: str) -> np.ndarray:
        if label not in self.labels:
            raise DataError(f"column not found (columns: {', '.join(self.labels[:12])}"
                            f"{', …' if len(self.labels) > 12 else ''})", file=self.path,
                            field=label, row=self.first_data_line - 1)
        return self.data[:, self.labels.index(label)]

    def line_of(self, index: int) -> int:
        return self.lines[index] if self.lines else self.first_data_line + index


def _yes_no(value: str, *, path: str, key: str, line: int) -> bool:
    v = value.strip().lower()
    if v in ("yes", "true", "1"):
        return True
    if v in ("no", "false", "0"):
        return False
    raise DataError(f"expected yes/no, got {value.strip()!r}", file=path, field=key, row=line)


def read_storage(path: str | os.PathLike) -> Storage:
    """Parse an OpenSim storage file (``.sto``/``.mot``); validates shape, numbers and time."""
    p = Path(path)
    fname = str(p)
    lines = read_text(p, fname).splitlines()
    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise DataError("no 'endheader' line: not an OpenSim storage file", file=fname)
    header: dict[str, str] = {}
    name = lines[0].strip() if end > 0 and "=" not in lines[0] else p.stem
    in_degrees = None
    for n, ln in enumerate(lines[:end], start=1):
        if "=" in ln:
            k, v = ln.split("=", 1)
            header[k.strip()] = v.strip()
            if k.strip().lower() == "indegrees":
                in_degrees = _yes_no(v, path=fname, key="inDegrees", line=n)
    # column labels: the first non-blank line after endheader
    i = end + 1
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i >= len(lines):
        raise DataError("no column labels after 'endheader'", file=fname, row=end + 2)
    label_line = i + 1
    labels = tuple(lines[i].split("\t") if "\t" in lines[i] else lines[i].split())
    labels = tuple(lb.strip() for lb in labels if lb.strip())
    if not labels or labels[0].lower() != "time":
        raise DataError(f"first column must be 'time', got {labels[0] if labels else '(none)'!r}",
                        file=fname, field=labels[0] if labels else None, row=label_line)
    dup = sorted({lb for lb in labels if labels.count(lb) > 1})
    if dup:
        raise DataError("duplicate column label", file=fname, field=dup[0], row=label_line)
    rows, line_nos = [], []
    for n in range(i + 1, len(lines)):
        ln = lines[n]
        if not ln.strip():
            continue
        cells = ln.split()
        if len(cells) != len(labels):
            raise DataError(f"expected {len(labels)} values (one per column label), found "
                            f"{len(cells)}", file=fname, row=n + 1)
        vals = []
        for lb, c in zip(labels, cells):
            try:
                x = float(c)
            except ValueError:
                raise DataError(f"not a number: {c!r}", file=fname, field=lb, row=n + 1) from None
            if not math.isfinite(x):
                raise DataError(f"not a finite number: {c!r}", file=fname, field=lb, row=n + 1)
            vals.append(x)
        rows.append(vals)
        line_nos.append(n + 1)
    if len(rows) < 2:
        raise DataError(f"needs at least 2 data rows, found {len(rows)}", file=fname,
                        row=label_line + 1)
    data = np.asarray(rows, dtype=float)
    dt = np.diff(data[:, 0])
    if (dt <= 0).any():
        k = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise DataError(f"time must increase strictly ({data[k - 1, 0]:g} then {data[k, 0]:g})",
                        file=fname, field=labels[0], row=line_nos[k])
    for key in ("nRows", "nColumns"):
        if key in header:
            expected = len(rows) if key == "nRows" else len(labels)
            try:
                ok = int(header[key]) == expected
            except ValueError:
                ok = False
            if not ok:
                hline = next(n for n, ln in enumerate(lines[:end], start=1)
                             if ln.split("=", 1)[0].strip() == key)
                raise DataError(f"header says {key}={header[key]} but the file has {expected}",
                                file=fname, field=key, row=hline)
    return Storage(path=fname, name=name, header=header, labels=labels, data=data,
                   first_data_line=line_nos[0], in_degrees=in_degrees, lines=tuple(line_nos))


def write_storage(path: str | os.PathLike, time: np.ndarray, columns: dict[str, np.ndarray], *,
                  in_degrees: bool, name: str | None = None) -> Path:
    """Write an OpenSim storage file (version 1 header, tab-separated) — for exports and tests."""
    p = Path(path)
    t = np.asarray(time, dtype=float)
    cols = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
    for k, v in cols.items():
        if v.shape != t.shape:
            raise ValueError(f"column {k}: shape {v.shape} != time shape {t.shape}")
    head = [name or p.stem, "version=1", f"nRows={t.size}", f"nColumns={len(cols) + 1}",
            f"inDegrees={'yes' if in_degrees else 'no'}", "endheader",
            "\t".join(["time", *cols])]
    body = np.column_stack([t, *cols.values()])
    rows = ["\t".join(f"{x:.10g}" for x in r) for r in body]
    p.write_text("\n".join(head + rows) + "\n", encoding="utf-8")
    return p


def export_trial(trial: Trial, out_dir: str | os.PathLike, *, side: str = "r") -> dict:
    """Write one loaded trial as OpenSim files: inverse kinematics ``.mot`` (degrees) and inverse
    dynamics ``.sto`` (N·m) — the inputs :func:`trial_from_opensim` (and ``solver run
    --kinematics/--moments``) read back.

    One gait cycle from heel strike (t = 0 s) to the next heel strike of the same leg
    (t = ``cycle_duration_s``; the periodic first frame is repeated there so the cycle is closed).
    The trial's primary leg is written as the ``side`` coordinates (``hip_flexion_r``,
    ``knee_angle_r``, ``*_moment``). Returns the paths and the cycle timing (s) needed to read the
    files back.
    """
    if side not in ("r", "l"):
        raise ValueError(f"side must be 'r' or 'l', got {side!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"subject{trial.subject_id}_{trial.condition}_trial{trial.trial}"
    t = np.append(trial.time_s, trial.cycle_duration_s)
    close = lambda a: np.append(a, a[0])  # noqa: E731 - periodic: frame 0 again at 100 %
    kin = write_storage(out / f"{stem}_ik.mot", t, {
        f"hip_flexion_{side}": np.rad2deg(close(trial.hip_flexion_rad)),
        f"knee_angle_{side}": np.rad2deg(close(trial.knee_angle_rad))}, in_degrees=True,
        name=f"{stem} inverse kinematics")
    mom = write_storage(out / f"{stem}_id.sto", t, {
        f"hip_flexion_{side}_moment": close(trial.hip_moment_nm),
        f"knee_angle_{side}_moment": close(trial.knee_moment_nm)}, in_degrees=False,
        name=f"{stem} inverse dynamics")
    return {"kinematics": str(kin), "moments": str(mom), "start_s": 0.0,
            "end_s": float(trial.cycle_duration_s),
            "toe_off_s": float(trial.toe_off_pct / 100.0 * trial.cycle_duration_s),
            "body_mass_kg": float(trial.body_mass_kg), "primary_leg": trial.primary_leg, "side": side}


def _cut_cycle(st: Storage, label: str, start_s: float, end_s: float, n_fit: int) -> np.ndarray:
    """Column ``label`` over [start_s, end_s], linearly interpolated onto phase k/n_fit
    (k = 0…n_fit), i.e. both end points included."""
    t = st.time
    if start_s < t[0] - 1e-9 or end_s > t[-1] + 1e-9:
        raise DataError(f"cycle [{start_s:g}, {end_s:g}] s is outside the file's time range "
                        f"[{t[0]:g}, {t[-1]:g}] s", file=st.path, field="time",
                        row=st.line_of(0 if start_s < t[0] else len(t) - 1))
    inside = np.count_nonzero((t >= start_s) & (t <= end_s))
    if inside < 10:
        raise DataError(f"only {inside} samples in the cycle [{start_s:g}, {end_s:g}] s "
                        "(need ≥ 10)", file=st.path, field="time", row=st.first_data_line)
    grid = start_s + (end_s - start_s) * np.arange(n_fit + 1) / n_fit
    return np.interp(grid, t, st.column(label))


def _check_range(values_deg: np.ndarray, st: Storage, label: str, coord: str,
                 start_s: float, end_s: float) -> None:
    lo, hi = ANGLE_RANGE_DEG[coord]
    t = st.time
    inside = (t >= start_s) & (t <= end_s)
    bad = inside & ((values_deg < lo) | (values_deg > hi))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise DataError(f"{coord} {values_deg[k]:g}° outside the physiological range {lo:g}…{hi:g}°"
                        " (check inDegrees)", file=st.path, field=label, row=st.line_of(k))


def trial_from_opensim(kinematics_path: str | os.PathLike, moments_path: str | os.PathLike, *,
                       start_s: float, end_s: float, subject_id: str, trial: int, condition: str,
                       body_mass_kg: float, toe_off_s: float | None = None,
                       toe_off_pct: float | None = None, side: str = "r", n_frames: int = 999,
                       angle_harmonics: int = smoothing.ANGLE_HARMONICS,
                       moment_harmonics: int = smoothing.MOMENT_HARMONICS,
                       shift_threshold: float | None = None,
                       in_degrees: bool | None = None, primary_leg: str | None = None) -> Trial:
    """One gait cycle (heel strike ``start_s`` to the same leg's next heel strike ``end_s``) from an
    inverse-kinematics ``.mot``/``.sto`` and an inverse-dynamics ``.sto``.

    Steps: cut both files to [start_s, end_s] and interpolate linearly onto 1000 uniform phases;
    remove the linear drift that makes the cycle's end differ from its start (so the periodic
    fit does not ring at heel strike; the mismatch is recorded in ``notes``); fit the Fourier
    series (angles ``angle_harmonics``, moments ``moment_harmonics``; level-shift offsets only if
    ``shift_threshold`` is given — lab data normally has none); evaluate on gait_pct =
    100·k/n_frames; velocities analytically (rad/s). Toe-off: ``toe_off_s`` (wrapped into the
    cycle; at most one cycle before or after it) or ``toe_off_pct``; if neither is given it is estimated from the knee-flexion velocity
    peak (``toe_off_estimated`` = True). ``in_degrees`` overrides the kinematics header; when the
    header has no ``inDegrees`` line and no override is given, degrees are assumed if any angle in
    the cycle exceeds π in magnitude. A measured GRF (OpenSim ExternalLoads) is attached with
    :func:`exopareto.datasets.grf.with_external_loads`.
    """
    kin = read_storage(kinematics_path)
    mom = read_storage(moments_path)
    if side not in ("r", "l"):
        raise ValueError(f"side must be 'r' or 'l', got {side!r}")
    if condition not in CONDITIONS:
        raise DataError(f"unknown condition {condition!r} (known: {', '.join(CONDITIONS)})",
                        field="condition")
    if not isinstance(subject_id, str) or not subject_id.strip():
        raise DataError("subject_id must be a non-empty string", field="subject_id")
    if isinstance(trial, bool) or not isinstance(trial, (int, np.integer)) or trial < 1:
        raise DataError(f"trial must be a positive integer, got {trial!r}", field="trial")
    mass = plausibility.check_body_mass(body_mass_kg, field="body_mass_kg")
    for name, v in (("start_s", start_s), ("end_s", end_s)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(v):
            raise DataError(f"{name} must be a finite time in s, got {v!r}", field=name)
    if end_s <= start_s:
        raise DataError(f"end_s ({end_s}) must be after start_s ({start_s})", field="end_s")
    if toe_off_s is not None and (isinstance(toe_off_s, bool) or not math.isfinite(float(toe_off_s))):
        raise DataError(f"toe_off_s must be a finite time in s, got {toe_off_s!r}", field="toe_off_s")
    if toe_off_pct is not None and (isinstance(toe_off_pct, bool) or not math.isfinite(float(toe_off_pct))):
        raise DataError(f"toe_off_pct must be a finite % of the cycle, got {toe_off_pct!r}", field="toe_off_pct")
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 10:
        raise ValueError(f"n_frames must be an integer ≥ 10, got {n_frames!r}")
    if toe_off_s is not None and toe_off_pct is not None:
        raise ValueError("give toe_off_s or toe_off_pct, not both")

    duration = float(end_s - start_s)
    notes: list[str] = []
    labels = {"hip_angle": f"hip_flexion_{side}", "knee_angle": f"knee_angle_{side}",
              "hip_moment": f"hip_flexion_{side}_moment", "knee_moment": f"knee_angle_{side}_moment"}
    for key in ("hip_angle", "knee_angle"):
        kin.column(labels[key])     # named error if absent
    for key in ("hip_moment", "knee_moment"):
        mom.column(labels[key])

    degrees = in_degrees if in_degrees is not None else kin.in_degrees
    if degrees is None:
        t = kin.time
        inside = (t >= start_s) & (t <= end_s)
        peak = max(np.abs(kin.column(labels[k])[inside]).max(initial=0.0)
                   for k in ("hip_angle", "knee_angle"))
        degrees = bool(peak > math.pi)
        notes.append(f"{kin.path}: no inDegrees header; assumed {'degrees' if degrees else 'radians'}"
                     f" (peak |angle| {peak:.3g})")
    to_deg = 1.0 if degrees else 180.0 / math.pi
    for key, coord in (("hip_angle", "hip_flexion"), ("knee_angle", "knee_angle")):
        _check_range(kin.column(labels[key]) * to_deg, kin, labels[key], coord, start_s, end_s)
    for key in ("hip_moment", "knee_moment"):
        col = mom.column(labels[key])
        t = mom.time
        bad = (t >= start_s) & (t <= end_s) & (np.abs(col) > MOMENT_ABS_MAX_NM)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataError(f"moment {col[k]:g} N·m exceeds ±{MOMENT_ABS_MAX_NM:g} N·m",
                            file=mom.path, field=labels[key], row=mom.line_of(k))

    n_fit = FIT_SAMPLES
    phase_fit = np.arange(n_fit + 1) / n_fit
    cut = {key: _cut_cycle(kin if key.endswith("angle") else mom, labels[key], start_s, end_s, n_fit)
           * (to_deg if key.endswith("angle") else 1.0) for key in labels}
    window = f"the window [{start_s:g}, {end_s:g}] s"
    plausibility.check_cycle_duration(end_s - start_s, field="end_s − start_s")
    plausibility.check_one_cycle(cut["hip_angle"], cut["knee_angle"], file=kin.path, field=labels["hip_angle"],
                                 window=window)
    for key, joint in (("hip_angle", "hip"), ("knee_angle", "knee")):
        plausibility.check_degrees_not_radians(cut[key], joint, file=kin.path, field=labels[key])
    for key, joint in (("hip_moment", "hip"), ("knee_moment", "knee")):
        plausibility.check_moment_per_kg(cut[key], mass, joint, file=mom.path, field=labels[key])
    cols = {}
    for key in labels:
        y = cut[key]
        mismatch = y[-1] - y[0]
        cols[key] = (y - mismatch * phase_fit)[:-1]
        unit = "°" if key.endswith("angle") else " N·m"
        notes.append(f"{labels[key]}: end − start mismatch {mismatch:+.3g}{unit} removed as a "
                     "linear drift")
    phase = np.arange(n_frames) / n_frames
    out = {}
    for key, y in cols.items():
        h = angle_harmonics if key.endswith("angle") else moment_harmonics
        fit = smoothing.fit_periodic(y, h, shift_threshold)
        out[key] = fit.on_grid(n_frames)
        if key.endswith("angle"):
            out[key + "_rate"] = fit.on_grid(n_frames, 1) / duration
        if fit.n_shifts():
            notes.append(f"{labels[key]}: {fit.n_shifts()} level shift(s) fitted as offsets")
    notes.append(f"Fourier harmonics: angles {angle_harmonics}, moments {moment_harmonics}")

    estimated = False
    lo, hi = plausibility.TOE_OFF_PLAUSIBLE_PCT
    if toe_off_s is not None:
        if not start_s - duration <= toe_off_s <= end_s + duration:   # wrapped by one cycle at most
            raise DataError(f"toe-off at {toe_off_s:g} s is more than one cycle away from the cycle "
                            f"[{start_s:g}, {end_s:g}] s (give the toe-off of this cycle, or of the one "
                            "just before or after it)", field="toe_off_s")
        pct = float(((toe_off_s - start_s) % duration) / duration * 100.0)
        if not lo <= pct <= hi:
            raise DataError(f"toe-off at {toe_off_s:g} s is {pct:.1f} % into the cycle [{start_s:g}, {end_s:g}] s, "
                            f"outside the {lo:g}–{hi:g} % of walking (check the event time and the leg)",
                            field="toe_off_s")
    elif toe_off_pct is not None:
        pct = float(toe_off_pct)
        if not lo <= pct <= hi:
            raise DataError(f"toe_off_pct {toe_off_pct} is outside the {lo:g}–{hi:g} % of walking",
                            field="toe_off_pct")
    else:
        pct = estimate_toe_off_from_knee(out["knee_angle_rate"], 100.0 * phase)
        estimated = True
        notes.append(f"toe-off estimated from the knee-flexion velocity peak: {pct:.2f} %")

    deg = math.pi / 180.0
    leg = primary_leg or {"r": "right", "l": "left"}[side]
    ankle = {}
    if kin.has(f"ankle_angle_{side}") and mom.has(f"ankle_angle_{side}_moment"):
        # data with the ankle: the measured ankle is used (the ankle model variant balances it)
        a_rad, a_speed, a_mom = measured_ankle_curves(kinematics_path, moments_path, start_s=start_s, end_s=end_s,
                                                      n_frames=n_frames, side=side, in_degrees=degrees)
        ankle = dict(ankle_angle_rad=a_rad, ankle_angle_speed_rad_s=a_speed, ankle_moment_nm=a_mom,
                     ankle_source="measured")
        notes.append(f"ankle_angle_{side}: measured (IK + ID)")
    frontal = {}
    if all(kin.has(f"{c}_{side}") and mom.has(f"{c}_{side}_moment") for c in FRONTAL_HIP_RANGE_DEG):
        # data with the frontal/transverse hip: measured (the frontal-hip model variant balances it)
        for c, rng in FRONTAL_HIP_RANGE_DEG.items():
            q, qd, mq = measured_coordinate_curves(kinematics_path, moments_path, c, rng, start_s=start_s,
                                                   end_s=end_s, n_frames=n_frames, side=side, in_degrees=degrees)
            frontal.update({f"{c}_rad": q, f"{c}_speed_rad_s": qd, f"{c}_moment_nm": mq})
        frontal["frontal_hip_source"] = "measured"
        notes.append(f"hip_adduction_{side}, hip_rotation_{side}: measured (IK + ID)")
    return Trial(
        **ankle, **frontal,
        subject_id=subject_id, trial=int(trial), condition=condition, body_mass_kg=mass,
        cycle_duration_s=duration, toe_off_pct=pct, toe_off_estimated=estimated,
        primary_leg=leg, gait_pct=100.0 * phase,
        hip_flexion_rad=out["hip_angle"] * deg, knee_angle_rad=out["knee_angle"] * deg,
        hip_flexion_speed_rad_s=out["hip_angle_rate"] * deg,
        knee_angle_speed_rad_s=out["knee_angle_rate"] * deg,
        hip_moment_nm=out["hip_moment"], knee_moment_nm=out["knee_moment"],
        source=f"opensim:{kin.path} [{start_s:g}, {end_s:g}] s + {mom.path}",
        notes=tuple(notes),
    )


def measured_ankle_curves(ik_path, id_path, *, start_s: float, end_s: float, n_frames: int, side: str = "r",
                          in_degrees: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured ankle of an OpenSim IK ``.mot``/``.sto`` and ID ``.sto`` over one cycle
    [start_s, end_s], on gait_pct = 100·k/n_frames: (angle rad, speed rad/s, moment N·m): linear interpolation, the end − start drift
    removed and the loaders' Fourier fit (as :func:`exopareto.datasets.opensim.trial_from_opensim`
    does for the hip and knee)."""
    return measured_coordinate_curves(ik_path, id_path, "ankle_angle", ANKLE_RANGE_DEG, start_s=start_s,
                                      end_s=end_s, n_frames=n_frames, side=side, in_degrees=in_degrees)


def measured_coordinate_curves(ik_path, id_path, coordinate: str, range_deg: tuple[float, float], *, start_s: float,
                               end_s: float, n_frames: int, side: str = "r", in_degrees: bool | None = None
                               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured rotational coordinate ``<coordinate>_<side>`` of an OpenSim IK and ID file over one cycle
    (:func:`measured_ankle_curves` for any coordinate): (angle rad, speed rad/s, moment N·m) on
    gait_pct = 100·k/n_frames; an angle outside ``range_deg`` (deg) is refused (units)."""
    kin, mom = read_storage(ik_path), read_storage(id_path)
    degrees = in_degrees if in_degrees is not None else (kin.in_degrees if kin.in_degrees is not None else True)
    fit_n = 1000
    grid = start_s + (end_s - start_s) * np.arange(fit_n + 1) / fit_n
    out = []
    for st, label, scale in ((kin, f"{coordinate}_{side}", math.pi / 180 if degrees else 1.0),
                             (mom, f"{coordinate}_{side}_moment", 1.0)):
        if start_s < st.time[0] - 1e-9 or end_s > st.time[-1] + 1e-9:
            raise DataError(f"cycle [{start_s:g}, {end_s:g}] s is outside the file's time range "
                            f"[{st.time[0]:g}, {st.time[-1]:g}] s", file=st.path, field="time")
        y = np.interp(grid, st.time, st.column(label)) * scale
        if st is kin:
            lo, hi = range_deg
            bad = np.flatnonzero((np.degrees(y) < lo) | (np.degrees(y) > hi))
            if bad.size:
                what = "ankle" if coordinate == "ankle_angle" else coordinate.replace("_", " ")
                raise DataError(f"{what} angle {np.degrees(y[bad[0]]):g}° outside {lo:g}…{hi:g}° (check inDegrees)",
                                file=st.path, field=label)
        phase = np.arange(fit_n + 1) / fit_n
        out.append((y - (y[-1] - y[0]) * phase)[:-1])
    fa = smoothing.fit_periodic(out[0], smoothing.ANGLE_HARMONICS, None)
    fm = smoothing.fit_periodic(out[1], smoothing.MOMENT_HARMONICS, None)
    dur = float(end_s - start_s)
    return fa.on_grid(n_frames), fa.on_grid(n_frames, 1) / dur, fm.on_grid(n_frames)


def estimate_toe_off_from_knee(knee_speed: np.ndarray, gait_pct: np.ndarray) -> float:
    """Toe-off (% cycle) ≈ phase of the peak knee-flexion velocity within 40–80 % of the cycle
    + :data:`TOE_OFF_AFTER_PEAK_KNEE_VELOCITY_PCT`."""
    speed = np.asarray(knee_speed, dtype=float)
    pct = np.asarray(gait_pct, dtype=float)
    window = (pct > 40.0) & (pct < 80.0)
    if not window.any():
        raise ValueError("gait_pct has no frame between 40 and 80 %")
    k = int(np.argmax(np.where(window, speed, -np.inf)))
    return float(pct[k] + TOE_OFF_AFTER_PEAK_KNEE_VELOCITY_PCT)
