"""Frontal- and transverse-plane hip (hip adduction and rotation): the measured values of OpenSim
files, and an estimate for data without them (docs/model.md, "Frontal-hip estimate").

The seed study's data has hip flexion and knee curves only; the frontal-hip model variant
(``hka_frontal``, docs/model.md) also balances the hip adduction and rotation moments — in stance
the hip abductors (gluteus medius/minimus, TFL) carry a large abduction moment (≈ 0.9 N·m/kg at
the shared Rajagopal walk's peak) that a sagittal model leaves out. Like the ankle estimate
(:mod:`exopareto.datasets.ankle`), the estimate is taken from *measured* walking — by default the
shared OpenSim Rajagopal walk (``opensim_rajagopal_walk``: IK ``hip_adduction_<side>``,
``hip_rotation_<side>`` in degrees, ID ``…_moment`` in N·m, both legs' complete cycles) — which is
the seed study's own subject 11, noload trial 1 (that folder's README §0) — normalised per phase
and re-scaled to each trial:

- events: from the vertical GRF of ``calcn_<side>`` at 20 N (heel strike, toe-off, next heel
  strike). Where the next heel strike is off the force plates (the walk's left foot: its GRF record
  ends at its toe-off), the cycle is the heel strike + the other side's stride duration (the walk's
  README estimates that left heel strike from markers at 1.988 s; this rule gives 1.980 s);
- time: stance (heel strike → toe-off) and swing (toe-off → next heel strike) each on a
  normalised phase s = 0…1; a trial's stance 0 ≤ g < toe-off maps to s = g / toe_off_pct, its swing
  to s = (g − toe-off)/(100 − toe-off) (the ankle estimate's rule);
- amplitude: the angles are used as measured (rad); the moments are normalised by the template
  subject's *weight-bearing* mass (mean total vertical GRF over a complete cycle / g, model-free; the
  largest of the sides' cycle means, because a cycle with a foot off the plates has a smaller mean)
  and multiplied by the mass the trial's legs carry — body mass unloaded, body + carried load
  loaded (:func:`exopareto.datasets.ankle.ankle_mass_kg`, the same weight the GRF and ankle
  estimates use);
- the template is the mean of the legs' normalised cycles; the estimate on the trial's grid is
  smoothed by the loaders' periodic Fourier fit (:data:`~exopareto.datasets.smoothing.ANGLE_HARMONICS`,
  :data:`~exopareto.datasets.smoothing.MOMENT_HARMONICS`), which gives the analytic angular speed.

Why total mass for the moment when loaded: the stance hip abduction moment is mostly the moment of
the ground reaction force about the hip centre in the frontal plane — the vertical GRF (the weight
on the feet) times its mediolateral lever arm (hip centre to centre of pressure) — so it scales with
the weight carried when the lever arm does not change. A backpack near the trunk's midline changes
that lever arm little; the scaling is the same assumption as the ankle estimate's (docs/model.md
gives its evidence and its bound, ≈ 10 % overstatement, from the study's own sagittal moments).

Sign conventions are OpenSim's Rajagopal model's (the walk's README §4.3): hip_adduction positive in
adduction, hip_rotation positive in internal rotation, moments positive in those directions (the
stance abduction moment < 0). MyoLeg's ``hip_adduction_r``/``hip_rotation_r`` have the same axes
and sign (tests/solver/test_frontal_hip.py).

Limits: one subject at one speed stands in for every subject, speed and load (and on the study's
subject 11 the estimate is in-sample); the loaded frontal hip is the unloaded shape with a heavier
moment (load carriage widens the step and changes pelvic motion; not modelled); the template's
double-support timing is only rescaled; measured frontal-hip data of OpenSim files
(:func:`exopareto.datasets.opensim.trial_from_opensim`) is preferred whenever present.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .ankle import ankle_mass_kg, check_phase_inputs, phase_mapped_curves
from .errors import DataError
from .grf import CONTACT_THRESHOLD_N, GRAVITY_M_S2, _edges, _force_for_body, read_external_loads
from .opensim import FRONTAL_HIP_RANGE_DEG, measured_coordinate_curves, read_storage
from .trial import Trial

#: The coordinates this module estimates (OpenSim names without the side suffix).
COORDINATES = tuple(FRONTAL_HIP_RANGE_DEG)
#: Samples of each normalised phase (stance, swing) of the template.
TEMPLATE_SAMPLES = 501
#: Plausible |frontal/transverse hip moment| per kg (N·m/kg): walking peaks at ≈ 0.7–1.1 (abduction,
#: the walk's README §5: 0.90) and ≈ 0.1–0.2 (rotation); catches unit mix-ups.
FRONTAL_MOMENT_ABS_MAX_NM_PER_KG = 3.0
#: The template's folder name beside the study data (the shared datasets folder).
EXAMPLE_BESIDE_DATA = "opensim_rajagopal_walk"


def template_paths_in(root: str | os.PathLike) -> tuple[Path, Path, Path]:
    """(IK .mot, ID .sto, ExternalLoads .xml) of the Rajagopal walk folder ``root``."""
    root = Path(root)
    return (root / "IK/ik_output_walk.mot", root / "ID/inverse_dynamics.sto",
            root / "ExperimentalData/grf_walk.xml")


def default_template_paths() -> tuple[Path, Path, Path]:
    """The template files: in ``$EXOPARETO_FRONTAL_HIP_TEMPLATE`` (a folder laid out like the shared
    Rajagopal walk: ``IK/ik_output_walk.mot``, ``ID/inverse_dynamics.sto``,
    ``ExperimentalData/grf_walk.xml``) if set, else :data:`EXAMPLE_BESIDE_DATA` beside the default
    study data folder (:func:`exopareto.datasets.paths.default_data_dir`)."""
    env = os.environ.get("EXOPARETO_FRONTAL_HIP_TEMPLATE")
    if env:
        return template_paths_in(Path(env).expanduser())
    from .paths import default_data_dir

    try:
        data = default_data_dir()
    except DataError as exc:
        raise DataError(f"{exc}; the frontal-hip template is looked for beside the data folder, or set "
                        "$EXOPARETO_FRONTAL_HIP_TEMPLATE to the OpenSim Rajagopal walk folder") from None
    return template_paths_in(Path(data).expanduser().absolute().parent / EXAMPLE_BESIDE_DATA)


def template_for_trial(trial: Trial) -> "FrontalHipTemplate":
    """The template for a trial: ``$EXOPARETO_FRONTAL_HIP_TEMPLATE`` if set; else, when the trial
    carries its GRF template path (set by the importer from the data folder), the Rajagopal walk
    beside that data folder if it is there; else :func:`default_template`."""
    if not os.environ.get("EXOPARETO_FRONTAL_HIP_TEMPLATE") and trial.grf_template_path:
        # <datasets>/opensim_gait10dof18musc/ExperimentalData/<file>.xml → <datasets>/opensim_rajagopal_walk
        root = Path(trial.grf_template_path).parents[2] / EXAMPLE_BESIDE_DATA
        paths = template_paths_in(root)
        if all(p.is_file() for p in paths):
            return _template_at(*(str(p) for p in paths))
    return default_template()


@functools.lru_cache(maxsize=8)
def _template_at(ik: str, idp: str, xml: str) -> "FrontalHipTemplate":
    return frontal_hip_template(ik, idp, xml)


@dataclass(frozen=True)
class FrontalHipTemplate:
    """Measured hip adduction/rotation angles (rad) and moments per weight-bearing mass (N·m/kg) per
    normalised phase.

    ``curves``: coordinate → (stance angle, stance moment, swing angle, swing moment), each
    (TEMPLATE_SAMPLES,) at s = 0…1 — the mean of ``per_side`` (side → the same dict of one leg).
    ``events_s``: side → (heel strike, toe-off, next heel strike) s; ``next_strike_estimated``: side
    → True where the next heel strike is the heel strike + the other side's stride.
    """

    s: np.ndarray
    curves: dict
    per_side: dict
    mass_kg: float
    stance_pct: float
    sides: tuple[str, ...]
    events_s: dict
    next_strike_estimated: dict
    source: str
    paths: tuple[str, str, str] = ("", "", "")

    def only(self, side: str) -> "FrontalHipTemplate":
        """The template of one side alone (for leave-one-leg-out checks)."""
        hs, to, nhs = self.events_s[side]
        return dataclasses.replace(self, curves=self.per_side[side], per_side={side: self.per_side[side]},
                                   stance_pct=100 * (to - hs) / (nhs - hs), sides=(side,),
                                   events_s={side: self.events_s[side]},
                                   next_strike_estimated={side: self.next_strike_estimated[side]})


def _side_events(xml_path, side: str, threshold_n: float) -> tuple[float, float, float | None]:
    """(heel strike, toe-off, next heel strike or None) of the first stance of ``calcn_<side>``."""
    ef, st, f = _force_for_body(xml_path, side)
    rise, fall = _edges(st.time, f[:, 1], threshold_n)
    for hs in rise:
        to = fall[fall > hs]
        if to.size:
            nxt = rise[rise > to[0]]
            return float(hs), float(to[0]), (float(nxt[0]) if nxt.size else None)
    raise DataError(f"no stance of calcn_{side} (vertical force rising above {threshold_n:g} N, then falling)",
                    file=st.path, field=ef.force_identifier + "y")


def _weight_bearing_mass_kg(xml_path, side: str, start_s: float, end_s: float) -> float:
    """Mean total vertical GRF of every external force over [start_s, end_s) / g (kg)."""
    ef, st, _ = _force_for_body(xml_path, side)
    t = st.time
    total = np.zeros_like(t)
    for other in read_external_loads(xml_path):
        ost = read_storage(other.data_file) if other.data_file != ef.data_file else st
        total = total + np.interp(t, ost.time, ost.column(other.force_identifier + "y"))
    cyc = (t >= start_s) & (t < end_s)
    return float(total[cyc].mean()) / GRAVITY_M_S2 if cyc.any() else float("nan")


def frontal_hip_template(ik_path=None, id_path=None, xml_path=None, sides: tuple[str, ...] = ("r", "l"),
                         threshold_n: float = CONTACT_THRESHOLD_N) -> FrontalHipTemplate:
    """Normalise one complete gait cycle of each side (module docstring) and average the sides.
    Paths default to :func:`default_template_paths`."""
    if ik_path is None or id_path is None or xml_path is None:
        d_ik, d_id, d_xml = default_template_paths()
        ik_path, id_path, xml_path = (p if p is not None else d for p, d in
                                      ((ik_path, d_ik), (id_path, d_id), (xml_path, d_xml)))
    ik_path, id_path, xml_path = Path(ik_path), Path(id_path), Path(xml_path)
    for p in (ik_path, id_path, xml_path):
        if not p.exists():
            raise DataError(f"frontal-hip template file not found: {p} (set $EXOPARETO_FRONTAL_HIP_TEMPLATE to "
                            "an OpenSim Rajagopal walk folder)", file=str(p))
    raw = {side: _side_events(xml_path, side, threshold_n) for side in sides}
    strides = [nhs - hs for hs, _, nhs in raw.values() if nhs is not None]
    if not strides:
        raise DataError("no side has a complete gait cycle on the force plates (heel strike, toe-off, next heel "
                        "strike)", file=str(xml_path), field="calcn_*")
    events, estimated = {}, {}
    for side, (hs, to, nhs) in raw.items():
        estimated[side] = nhs is None
        events[side] = (hs, to, nhs if nhs is not None else hs + float(np.mean(strides)))
    kin, mom = read_storage(ik_path), read_storage(id_path)
    degrees = kin.in_degrees if kin.in_degrees is not None else True
    to_rad = math.pi / 180.0 if degrees else 1.0
    mass = max(_weight_bearing_mass_kg(xml_path, side, hs, nhs) for side, (hs, _, nhs) in events.items())
    if not (math.isfinite(mass) and mass > 0):
        raise DataError(f"mean vertical GRF over the cycles is {mass * GRAVITY_M_S2:g} N (expected > 0)",
                        file=str(xml_path), field="calcn_*")
    s = np.linspace(0.0, 1.0, TEMPLATE_SAMPLES)
    per_side = {}
    for side, (hs, to, nhs) in events.items():
        for st in (kin, mom):
            if hs < st.time[0] - 1e-9 or nhs > st.time[-1] + 1e-9:
                raise DataError(f"cycle [{hs:g}, {nhs:g}] s of side {side} is outside the file's time range "
                                f"[{st.time[0]:g}, {st.time[-1]:g}] s", file=st.path, field="time")
        ts_st, ts_sw = hs + s * (to - hs), to + s * (nhs - to)
        inside = (kin.time >= hs) & (kin.time <= nhs)
        curves = {}
        for c in COORDINATES:
            label = f"{c}_{side}"
            if not kin.has(label):
                raise DataError(f"column {label!r} not found", file=kin.path, field=label)
            if not mom.has(label + "_moment"):
                raise DataError(f"column {label + '_moment'!r} not found", file=mom.path, field=label + "_moment")
            ang = kin.column(label) * to_rad
            lo, hi = FRONTAL_HIP_RANGE_DEG[c]
            deg = ang * 180 / math.pi
            bad = np.flatnonzero(inside & ((deg < lo) | (deg > hi)))
            if bad.size:
                raise DataError(f"{c.replace('_', ' ')} angle {deg[bad[0]]:g}° outside {lo:g}…{hi:g}° (check "
                                "inDegrees)", file=kin.path, field=label, row=kin.line_of(int(bad[0])))
            mo = mom.column(label + "_moment")
            curves[c] = (np.interp(ts_st, kin.time, ang), np.interp(ts_st, mom.time, mo) / mass,
                         np.interp(ts_sw, kin.time, ang), np.interp(ts_sw, mom.time, mo) / mass)
            peak = max(np.abs(curves[c][1]).max(), np.abs(curves[c][3]).max())
            if peak > FRONTAL_MOMENT_ABS_MAX_NM_PER_KG:
                raise DataError(f"{c} moment reaches {peak:.3g} N·m/kg, beyond ±{FRONTAL_MOMENT_ABS_MAX_NM_PER_KG:g} "
                                "(units?)", file=mom.path, field=label + "_moment")
        per_side[side] = curves
    mean = {c: tuple(np.mean([per_side[sd][c][i] for sd in per_side], axis=0) for i in range(4))
            for c in COORDINATES}
    stance_pct = float(np.mean([100 * (to - hs) / (nhs - hs) for hs, to, nhs in events.values()]))
    return FrontalHipTemplate(s=s, curves=mean, per_side=per_side, mass_kg=mass, stance_pct=stance_pct,
                              sides=tuple(sides), events_s=events, next_strike_estimated=estimated,
                              source=f"{ik_path} + {id_path} (events: {xml_path}; sides {', '.join(sides)})",
                              paths=(str(ik_path), str(id_path), str(xml_path)))


@functools.lru_cache(maxsize=4)
def default_template() -> FrontalHipTemplate:
    """:func:`frontal_hip_template` of the default files, once per process."""
    return frontal_hip_template()


@dataclass(frozen=True)
class CoordinateCurves:
    """One coordinate's angle (rad), speed (rad/s) and moment (N·m) on a trial's grid."""

    angle_rad: np.ndarray
    speed_rad_s: np.ndarray
    moment_nm: np.ndarray


def estimate_frontal_hip(gait_pct: np.ndarray, toe_off_pct: float, cycle_duration_s: float, mass_kg: float,
                         template: FrontalHipTemplate, *, smooth: bool = True) -> dict[str, CoordinateCurves]:
    """The template on a trial's periodic gait-% grid (``gait_pct`` = 100·k/n), per coordinate of
    :data:`COORDINATES`: stance and swing each mapped onto the template's, the moment × ``mass_kg``;
    Fourier-smoothed (``smooth``) with the loaders' harmonics, the speed analytic (rad/s)."""
    check_phase_inputs(toe_off_pct, cycle_duration_s, mass_kg)
    out = {}
    for c in COORDINATES:
        sa, sm, wa, wm = template.curves[c]
        out[c] = CoordinateCurves(*phase_mapped_curves(gait_pct, toe_off_pct, cycle_duration_s, mass_kg,
                                                       template.s, sa, sm, wa, wm, smooth=smooth))
    return out


def with_estimated_frontal_hip(trial: Trial, template: FrontalHipTemplate | None = None) -> Trial:
    """``trial`` with hip adduction and rotation estimated (:func:`estimate_frontal_hip`) unless it
    already has them."""
    if trial.hip_adduction_rad is not None and trial.hip_rotation_rad is not None:
        return trial
    tpl = template if template is not None else template_for_trial(trial)
    mass = ankle_mass_kg(trial.body_mass_kg, trial.carried_load_kg)
    est = estimate_frontal_hip(trial.gait_pct, trial.toe_off_pct, trial.cycle_duration_s, mass, tpl)
    fields = {}
    for c, cv in est.items():
        fields.update({f"{c}_rad": cv.angle_rad, f"{c}_speed_rad_s": cv.speed_rad_s, f"{c}_moment_nm": cv.moment_nm})
    note = (f"hip adduction/rotation estimated from {tpl.source}: per-phase time-normalised to toe-off "
            f"{trial.toe_off_pct:.1f} %, moment × {mass:.1f} kg")
    return dataclasses.replace(trial, **fields, frontal_hip_source="estimated", notes=trial.notes + (note,))


def measured_frontal_hip(ik_path, id_path, *, start_s: float, end_s: float, n_frames: int, side: str = "r",
                         in_degrees: bool | None = None) -> dict[str, CoordinateCurves]:
    """Measured hip adduction and rotation of an OpenSim IK and ID file over one cycle, on
    gait_pct = 100·k/n_frames (:func:`exopareto.datasets.opensim.measured_coordinate_curves`)."""
    return {c: CoordinateCurves(*measured_coordinate_curves(ik_path, id_path, c, FRONTAL_HIP_RANGE_DEG[c],
                                                            start_s=start_s, end_s=end_s, n_frames=n_frames,
                                                            side=side, in_degrees=in_degrees))
            for c in COORDINATES}


def rms_difference(estimate: dict[str, CoordinateCurves], measured: dict[str, CoordinateCurves],
                   mass_kg: float) -> dict:
    """Per coordinate: RMS of estimate − measurement (angle deg, moment N·m/kg) and correlations,
    and the measured/estimated peak abduction moment (N·m/kg, positive)."""
    out = {}
    for c in COORDINATES:
        e, m = estimate[c], measured[c]
        out[c] = {"angle_rms_deg": float(np.sqrt(np.mean(np.degrees(e.angle_rad - m.angle_rad) ** 2))),
                  "moment_rms_nm_per_kg": float(np.sqrt(np.mean(((e.moment_nm - m.moment_nm) / mass_kg) ** 2))),
                  "angle_r": float(np.corrcoef(e.angle_rad, m.angle_rad)[0, 1]),
                  "moment_r": float(np.corrcoef(e.moment_nm, m.moment_nm)[0, 1]),
                  "measured_moment_range_nm_per_kg": float(np.ptp(m.moment_nm) / mass_kg)}
    ea, ma = estimate["hip_adduction"], measured["hip_adduction"]
    out["measured_peak_abduction_nm_per_kg"] = float(-ma.moment_nm.min() / mass_kg)
    out["estimated_peak_abduction_nm_per_kg"] = float(-ea.moment_nm.min() / mass_kg)
    return out


def template_self_check(template: FrontalHipTemplate | None = None, n_frames: int = 500, side: str = "r",
                        leave_out: bool = True) -> dict:
    """The estimate vs the template subject's own measured frontal hip of ``side`` (its own heel
    strike, toe-off and weight-bearing mass). ``leave_out`` (default): the template is built from the
    other leg only — the leave-one-leg-out (out-of-sample) check."""
    tpl = template if template is not None else default_template()
    ik, idp, _ = tpl.paths
    hs, to, nhs = tpl.events_s[side]
    use = tpl
    if leave_out:
        other = [s for s in tpl.sides if s != side]
        if not other:
            raise ValueError("leave_out needs a template of two sides")
        use = tpl.only(other[0])
    g = 100.0 * np.arange(n_frames) / n_frames
    est = estimate_frontal_hip(g, 100 * (to - hs) / (nhs - hs), nhs - hs, tpl.mass_kg, use)
    meas = measured_frontal_hip(ik, idp, start_s=hs, end_s=nhs, n_frames=n_frames, side=side)
    out = rms_difference(est, meas, tpl.mass_kg)
    out["events_s"] = (hs, to, nhs)
    out["next_strike_estimated"] = bool(tpl.next_strike_estimated[side])
    return out
