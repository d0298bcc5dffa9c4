"""Ankle (talocrural) angle and moment: the measured ankle of OpenSim files, and an estimate for data
without one (docs/reactions.md, "Ankle estimate").

The seed study's data has hip and knee curves only; the ankle model variant (``sagittal_hka``,
docs/model.md) also balances the ankle moment. Like the GRF estimate (:mod:`exopareto.datasets.grf`),
the ankle is taken from *measured* walking — by default OpenSim's Gait10dof18musc example
(subject01, IK ``ankle_angle_<side>`` in degrees and ID ``ankle_angle_<side>_moment`` in N·m, both
legs' complete cycles, gait events from the vertical GRF at 20 N) — normalised per phase and
re-scaled to each trial:

- time: each template cycle is cut into stance (heel strike → toe-off) and swing (toe-off → next
  heel strike), each on a normalised phase s = 0…1 (:func:`ankle_template`); a trial's stance
  0 ≤ g < toe-off maps to stance s = g / toe_off_pct, its swing to s = (g − toe-off)/(100 − toe-off);
- amplitude: the angle is used as measured (rad); the moment is normalised by the template
  subject's *weight-bearing* mass (mean total vertical GRF over the cycle / g, model-free) and
  multiplied by the mass the trial's legs carry — body mass unloaded, body + carried load loaded
  (:func:`ankle_mass_kg`, the same weight the GRF estimate uses);
- the template is the mean of the legs' normalised cycles; the estimate on the trial's grid is
  smoothed by the loaders' periodic Fourier fit (:data:`~exopareto.datasets.smoothing.ANGLE_HARMONICS`,
  :data:`~exopareto.datasets.smoothing.MOMENT_HARMONICS`), which gives the analytic angular speed.

Why total mass for the moment when loaded: in stance the plantarflexion moment is dominated by
the ground reaction force's moment about the ankle, and the GRF scales with the weight on the
feet; Huang & Kuo (2014, J Exp Biol 217:605–613, doi:10.1242/jeb.091587) measured joint work
rising approximately linearly with backpack load up to 40 % of body weight, the largest increase at
the ankle during push-off. The study's own data bounds the error of proportional scaling: its
loaded/unloaded peak hip and stance knee moments grow ×1.37 and ×1.31 for a ×1.47 larger carried
mass (7 subjects, docs/reactions.md), so proportional scaling may overstate the loaded ankle
moment by up to ≈ 10 %.

Sign conventions are OpenSim's (Rajagopal and Gait10dof18musc alike): ankle_angle positive in
dorsiflexion, moment positive in the dorsiflexion direction (stance plantarflexion moment < 0).

Limits (docs/reactions.md): one subject at one speed (1.2 m/s) stands in for every subject,
speed and load; the loaded ankle is the unloaded shape with a heavier moment (load carriage
changes timing and angles little at the ankle but is not modelled); the template's double-support
timing is only rescaled; the measured ankle of OpenSim files is preferred whenever present.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import smoothing
from .errors import DataError
from .grf import CONTACT_THRESHOLD_N, GRAVITY_M_S2, _edges, _force_for_body, read_external_loads
from .opensim import ANKLE_RANGE_DEG, measured_ankle_curves, read_storage
from .trial import Trial

#: Samples of each normalised phase (stance, swing) of the template.
TEMPLATE_SAMPLES = 501
#: Plausible |ankle moment| per kg (N·m/kg): walking peaks at ≈ 1.5–1.8; catches unit mix-ups.
ANKLE_MOMENT_ABS_MAX_NM_PER_KG = 4.0


#: The template example's folder name beside the study data (the shared datasets folder).
EXAMPLE_BESIDE_DATA = "opensim_gait10dof18musc"


def template_paths_in(root: str | os.PathLike) -> tuple[Path, Path, Path]:
    """(IK .mot, ID .sto, ExternalLoads .xml) of the Gait10dof18musc example folder ``root``."""
    root = Path(root)
    return (root / "IK/subject01_walk_IK.mot", root / "ID/subject01_walk_ID.sto",
            root / "ExperimentalData/subject01_walk_grf.xml")


def default_template_paths() -> tuple[Path, Path, Path]:
    """(IK .mot, ID .sto, ExternalLoads .xml) of the template: in ``$EXOPARETO_ANKLE_TEMPLATE`` (the
    folder of the Gait10dof18musc example, with ``IK/``, ``ID/``, ``ExperimentalData/``) if set, else
    in :data:`EXAMPLE_BESIDE_DATA` beside the default study data folder
    (:func:`exopareto.datasets.paths.default_data_dir`; nothing derives from the install location)."""
    env = os.environ.get("EXOPARETO_ANKLE_TEMPLATE")
    if env:
        return template_paths_in(Path(env).expanduser())
    from .paths import default_data_dir

    try:
        data = default_data_dir()
    except DataError as exc:
        raise DataError(f"{exc}; the ankle template is looked for beside the data folder, or set "
                        "$EXOPARETO_ANKLE_TEMPLATE to the OpenSim Gait10dof18musc example folder") from None
    return template_paths_in(Path(data).expanduser().absolute().parent / EXAMPLE_BESIDE_DATA)


def template_for_trial(trial: Trial) -> "AnkleTemplate":
    """The template for a trial: ``$EXOPARETO_ANKLE_TEMPLATE`` if set; else, when the trial carries
    its GRF template (``grf_template_path``, set by the importer from the data folder) and that file
    sits in a Gait10dof18musc example folder, that example; else :func:`default_template`."""
    if not os.environ.get("EXOPARETO_ANKLE_TEMPLATE") and trial.grf_template_path:
        root = Path(trial.grf_template_path).parents[1]
        paths = template_paths_in(root)
        if all(p.is_file() for p in paths):
            return _template_at(*(str(p) for p in paths))
    return default_template()


@functools.lru_cache(maxsize=8)
def _template_at(ik: str, idp: str, xml: str) -> "AnkleTemplate":
    return ankle_template(ik, idp, xml)


@dataclass(frozen=True)
class AnkleTemplate:
    """Measured ankle angle (rad) and moment per weight-bearing mass (N·m/kg), per normalised phase.

    ``stance_*``/``swing_*`` (TEMPLATE_SAMPLES,) at s = 0…1 of stance (heel strike → toe-off) and
    swing (toe-off → next heel strike): the mean of ``per_side`` (side → (stance angle, stance
    moment, swing angle, swing moment)). ``mass_kg``: the template subject's weight-bearing mass.
    ``stance_pct``: the template's own stance duration, % cycle (mean of the sides).
    """

    s: np.ndarray
    stance_angle_rad: np.ndarray
    stance_moment_nm_per_kg: np.ndarray
    swing_angle_rad: np.ndarray
    swing_moment_nm_per_kg: np.ndarray
    mass_kg: float
    stance_pct: float
    sides: tuple[str, ...]
    per_side: dict
    events_s: dict           #: side → (heel strike, toe-off, next heel strike), s
    source: str
    paths: tuple[str, str, str] = ("", "", "")   #: (IK, ID, ExternalLoads) files it was made from

    def only(self, side: str) -> "AnkleTemplate":
        """The template of one side alone (for leave-one-out checks)."""
        sa, sm, wa, wm = self.per_side[side]
        hs, to, nhs = self.events_s[side]
        return dataclasses.replace(self, stance_angle_rad=sa, stance_moment_nm_per_kg=sm, swing_angle_rad=wa,
                                   swing_moment_nm_per_kg=wm, stance_pct=100 * (to - hs) / (nhs - hs),
                                   sides=(side,), per_side={side: self.per_side[side]},
                                   events_s={side: self.events_s[side]})


def _cycle_events(xml_path, side: str, threshold_n: float) -> tuple[float, float, float]:
    ef, st, f = _force_for_body(xml_path, side)
    rise, fall = _edges(st.time, f[:, 1], threshold_n)
    for hs in rise:
        to = fall[fall > hs]
        if to.size and np.any(rise > to[0]):
            return float(hs), float(to[0]), float(rise[rise > to[0]][0])
    raise DataError(f"no complete stance and cycle of calcn_{side} (vertical force rising above {threshold_n:g} N, "
                    "falling, rising again)", file=st.path, field=ef.force_identifier + "y")


def _column(st, label: str):
    if not st.has(label):
        raise DataError(f"column {label!r} not found", file=st.path, field=label)
    return st.column(label)


def ankle_template(ik_path=None, id_path=None, xml_path=None, sides: tuple[str, ...] = ("r", "l"),
                   threshold_n: float = CONTACT_THRESHOLD_N) -> AnkleTemplate:
    """Normalise the first complete gait cycle of each side in ``sides`` (events from the vertical
    GRF of ``calcn_<side>``) and average the sides (see the module docstring). Paths default to
    :func:`default_template_paths`."""
    if ik_path is None or id_path is None or xml_path is None:
        d_ik, d_id, d_xml = default_template_paths()
        ik_path, id_path, xml_path = (p if p is not None else d for p, d in
                                      ((ik_path, d_ik), (id_path, d_id), (xml_path, d_xml)))
    ik_path, id_path, xml_path = Path(ik_path), Path(id_path), Path(xml_path)
    for p in (ik_path, id_path, xml_path):
        if not p.exists():
            raise DataError(f"ankle template file not found: {p} (set $EXOPARETO_ANKLE_TEMPLATE to an OpenSim "
                            "walking example folder)", file=str(p))
    kin, mom = read_storage(ik_path), read_storage(id_path)
    degrees = kin.in_degrees if kin.in_degrees is not None else True
    to_rad = math.pi / 180.0 if degrees else 1.0
    # weight-bearing mass: mean summed vertical GRF of every external force over the first side's cycle
    s = np.linspace(0.0, 1.0, TEMPLATE_SAMPLES)
    per_side, events = {}, {}
    mass = None
    for side in sides:
        hs, to, nhs = _cycle_events(xml_path, side, threshold_n)
        for st in (kin, mom):
            if hs < st.time[0] - 1e-9 or nhs > st.time[-1] + 1e-9:
                raise DataError(f"cycle [{hs:g}, {nhs:g}] s of side {side} is outside the file's time range "
                                f"[{st.time[0]:g}, {st.time[-1]:g}] s", file=st.path, field="time")
        if mass is None:
            ef, st, _ = _force_for_body(xml_path, side)
            t = st.time
            total = np.zeros_like(t)
            for other in read_external_loads(xml_path):
                ost = read_storage(other.data_file) if other.data_file != ef.data_file else st
                total = total + np.interp(t, ost.time, ost.column(other.force_identifier + "y"))
            cyc = (t >= hs) & (t < nhs)
            mass = float(total[cyc].mean()) / GRAVITY_M_S2
            if not (math.isfinite(mass) and mass > 0):
                raise DataError(f"mean vertical GRF over the cycle is {mass * GRAVITY_M_S2:g} N (expected > 0)",
                                file=st.path, field=ef.force_identifier + "y")
        ang = _column(kin, f"ankle_angle_{side}") * to_rad
        mo = _column(mom, f"ankle_angle_{side}_moment")
        inside = (kin.time >= hs) & (kin.time <= nhs)
        lo, hi = ANKLE_RANGE_DEG
        if np.any((ang[inside] * 180 / math.pi < lo) | (ang[inside] * 180 / math.pi > hi)):
            k = int(np.flatnonzero(inside & ((ang * 180 / math.pi < lo) | (ang * 180 / math.pi > hi)))[0])
            raise DataError(f"ankle angle {ang[k] * 180 / math.pi:g}° outside {lo:g}…{hi:g}° (check inDegrees)",
                            file=kin.path, field=f"ankle_angle_{side}", row=kin.line_of(k))
        ts_st, ts_sw = hs + s * (to - hs), to + s * (nhs - to)
        per_side[side] = (np.interp(ts_st, kin.time, ang), np.interp(ts_st, mom.time, mo) / mass,
                          np.interp(ts_sw, kin.time, ang), np.interp(ts_sw, mom.time, mo) / mass)
        events[side] = (hs, to, nhs)
    if np.abs(np.concatenate([np.r_[v[1], v[3]] for v in per_side.values()])).max() > ANKLE_MOMENT_ABS_MAX_NM_PER_KG:
        raise DataError(f"ankle moment exceeds ±{ANKLE_MOMENT_ABS_MAX_NM_PER_KG:g} N·m/kg (units?)",
                        file=mom.path, field="ankle_angle_*_moment")
    mean = [np.mean([v[i] for v in per_side.values()], axis=0) for i in range(4)]
    stance_pct = float(np.mean([100 * (to - hs) / (nhs - hs) for hs, to, nhs in events.values()]))
    return AnkleTemplate(s=s, stance_angle_rad=mean[0], stance_moment_nm_per_kg=mean[1], swing_angle_rad=mean[2],
                         swing_moment_nm_per_kg=mean[3], mass_kg=mass, stance_pct=stance_pct, sides=tuple(sides),
                         per_side=per_side, events_s=events,
                         source=f"{ik_path} + {id_path} (events: {xml_path}; sides {', '.join(sides)})",
                         paths=(str(ik_path), str(id_path), str(xml_path)))


@functools.lru_cache(maxsize=4)
def default_template() -> AnkleTemplate:
    """:func:`ankle_template` of the default files, once per process (~0.1 s)."""
    return ankle_template()


def ankle_mass_kg(body_mass_kg: float, carried_load_kg: float = 0.0) -> float:
    """Mass the legs carry (kg): body mass + carried load (the moment's scale; see the module docstring)."""
    return float(body_mass_kg) + float(carried_load_kg)


@dataclass(frozen=True)
class AnkleCurves:
    """Ankle angle (rad), speed (rad/s) and moment (N·m) on a trial's grid."""

    angle_rad: np.ndarray
    speed_rad_s: np.ndarray
    moment_nm: np.ndarray


def check_phase_inputs(toe_off_pct: float, cycle_duration_s: float, mass_kg: float) -> None:
    """DataError naming the field unless 0 < toe-off < 100 % gait cycle, the cycle duration > 0 s and
    the mass > 0 kg (the inputs of a per-phase template estimate)."""
    if not (0.0 < float(toe_off_pct) < 100.0):
        raise DataError(f"toe_off_pct {toe_off_pct!r} must be within (0, 100) %", field="toe_off_pct")
    if not (math.isfinite(cycle_duration_s) and cycle_duration_s > 0):
        raise DataError(f"cycle_duration_s {cycle_duration_s!r} must be > 0 s", field="cycle_duration_s")
    if not (math.isfinite(mass_kg) and mass_kg > 0):
        raise DataError(f"mass {mass_kg!r} kg must be > 0", field="body_mass_kg")


def phase_mapped_curves(gait_pct: np.ndarray, toe_off_pct: float, cycle_duration_s: float, mass_kg: float,
                        s: np.ndarray, stance_angle_rad: np.ndarray, stance_moment_nm_per_kg: np.ndarray,
                        swing_angle_rad: np.ndarray, swing_moment_nm_per_kg: np.ndarray, *,
                        smooth: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(angle rad, speed rad/s, moment N·m) of one coordinate's per-phase template on a trial's
    periodic gait-% grid (``gait_pct`` = 100·k/n): stance (0…toe-off %) and swing (toe-off…100 %)
    each mapped onto the template's normalised phase ``s`` (0…1), the moment × ``mass_kg``;
    Fourier-smoothed (``smooth``) with the loaders' harmonics and the speed analytic, else the speed
    by periodic central differences. Inputs are checked by :func:`check_phase_inputs`."""
    g = np.asarray(gait_pct, float)
    t = float(toe_off_pct)
    check_phase_inputs(toe_off_pct, cycle_duration_s, mass_kg)
    stance = g < t
    x = np.where(stance, g / t, (g - t) / (100.0 - t))
    ang = np.where(stance, np.interp(x, s, stance_angle_rad), np.interp(x, s, swing_angle_rad))
    mom = np.where(stance, np.interp(x, s, stance_moment_nm_per_kg), np.interp(x, s, swing_moment_nm_per_kg)) * mass_kg
    n = g.size
    if smooth:
        fa = smoothing.fit_periodic(ang, min(smoothing.ANGLE_HARMONICS, (n - 1) // 2), None)
        fm = smoothing.fit_periodic(mom, min(smoothing.MOMENT_HARMONICS, (n - 1) // 2), None)
        return fa.on_grid(n), fa.on_grid(n, 1) / cycle_duration_s, fm.on_grid(n)
    speed = (np.roll(ang, -1) - np.roll(ang, 1)) / (2.0 / n * cycle_duration_s)
    return ang, speed, mom


def estimate_ankle(gait_pct: np.ndarray, toe_off_pct: float, cycle_duration_s: float, mass_kg: float,
                   template: AnkleTemplate, *, smooth: bool = True) -> AnkleCurves:
    """The template on a trial's periodic gait-% grid (``gait_pct`` = 100·k/n): stance and swing
    each mapped onto the template's (module docstring), the moment × ``mass_kg``; Fourier-smoothed
    (``smooth``) with the loaders' harmonics, the speed analytic (rad/s)."""
    return AnkleCurves(*phase_mapped_curves(
        gait_pct, toe_off_pct, cycle_duration_s, mass_kg, template.s, template.stance_angle_rad,
        template.stance_moment_nm_per_kg, template.swing_angle_rad, template.swing_moment_nm_per_kg, smooth=smooth))


def with_estimated_ankle(trial: Trial, template: AnkleTemplate | None = None) -> Trial:
    """``trial`` with the ankle estimated (:func:`estimate_ankle`) unless it already has one."""
    if trial.ankle_angle_rad is not None:
        return trial
    tpl = template if template is not None else template_for_trial(trial)
    mass = ankle_mass_kg(trial.body_mass_kg, trial.carried_load_kg)
    c = estimate_ankle(trial.gait_pct, trial.toe_off_pct, trial.cycle_duration_s, mass, tpl)
    note = (f"ankle estimated from {tpl.source}: per-phase time-normalised to toe-off {trial.toe_off_pct:.1f} %, "
            f"moment × {mass:.1f} kg")
    return dataclasses.replace(trial, ankle_angle_rad=c.angle_rad, ankle_angle_speed_rad_s=c.speed_rad_s,
                               ankle_moment_nm=c.moment_nm, ankle_source="estimated", notes=trial.notes + (note,))


def measured_ankle(ik_path, id_path, *, start_s: float, end_s: float, n_frames: int, side: str = "r",
                   in_degrees: bool | None = None) -> AnkleCurves:
    """Measured ankle of an OpenSim IK and ID file over one cycle, on gait_pct = 100·k/n_frames
    (:func:`exopareto.datasets.opensim.measured_ankle_curves`)."""
    return AnkleCurves(*measured_ankle_curves(ik_path, id_path, start_s=start_s, end_s=end_s, n_frames=n_frames,
                                              side=side, in_degrees=in_degrees))


def template_self_check(template: AnkleTemplate | None = None, n_frames: int = 500, side: str = "r",
                        leave_out: bool = False) -> dict:
    """The estimate vs the template subject's own measured ankle of ``side`` (its own heel strike,
    toe-off and weight-bearing mass): RMS angle (deg) and moment (N·m/kg) over the cycle.
    ``leave_out``: the template is built from the other side only (an out-of-sample check)."""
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
    est = estimate_ankle(g, 100 * (to - hs) / (nhs - hs), nhs - hs, tpl.mass_kg, use)
    meas = measured_ankle(ik, idp, start_s=hs, end_s=nhs, n_frames=n_frames, side=side)
    return rms_difference(est, meas, tpl.mass_kg)


def rms_difference(estimate: AnkleCurves, measured: AnkleCurves, mass_kg: float) -> dict:
    """RMS and correlation of an estimate vs a measurement (angle deg, moment N·m/kg)."""
    da = np.degrees(estimate.angle_rad - measured.angle_rad)
    dm = (estimate.moment_nm - measured.moment_nm) / mass_kg
    return {"angle_rms_deg": float(np.sqrt(np.mean(da ** 2))),
            "moment_rms_nm_per_kg": float(np.sqrt(np.mean(dm ** 2))),
            "angle_r": float(np.corrcoef(estimate.angle_rad, measured.angle_rad)[0, 1]),
            "moment_r": float(np.corrcoef(estimate.moment_nm, measured.moment_nm)[0, 1]),
            "measured_peak_plantarflexion_nm_per_kg": float(-measured.moment_nm.min() / mass_kg),
            "estimated_peak_plantarflexion_nm_per_kg": float(-estimate.moment_nm.min() / mass_kg)}


def rajagopal_walk_check(data_dir=None, study_dir=None, n_frames: int = 500, template: AnkleTemplate | None = None
                         ) -> dict:
    """The estimate for the study's subject 11, noload trial 1 (its trials.csv heel strikes, toe-off
    and body mass) vs that trial's measured right ankle in the shared OpenSim Rajagopal walk
    (``IK/ik_output_walk.mot``, ``ID/inverse_dynamics.sto``; the same walk, its README §0):
    RMS angle (deg), moment (N·m/kg), correlations. An independent check (another subject)."""
    from .bonab2021 import load_trial_table

    if data_dir is None:
        from .paths import default_data_dir

        data_dir = Path(default_data_dir()).expanduser().absolute().parent / "opensim_rajagopal_walk"
    root = Path(data_dir)
    df = load_trial_table(study_dir)
    row = df.filter((df["subject_id"] == "11") & (df["trial"] == 1) & (df["condition"] == "noload")).row(0, named=True)
    tpl = template if template is not None else default_template()
    g = 100.0 * np.arange(n_frames) / n_frames
    est = estimate_ankle(g, row["toe_off_pct"], row["cycle_duration_s"], row["body_mass_kg"], tpl)
    meas = measured_ankle(root / "IK/ik_output_walk.mot", root / "ID/inverse_dynamics.sto",
                          start_s=row["cycle_start_s"], end_s=row["cycle_end_s"], n_frames=n_frames, side="r")
    out = rms_difference(est, meas, row["body_mass_kg"])
    out["angle_offset_deg"] = float(np.degrees(np.mean(est.angle_rad - meas.angle_rad)))
    return out
