"""The in-memory gait trial every importer produces and the solver consumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CONDITIONS = ("noload", "loaded")


#: Trial fields (angle rad, speed rad/s, net moment N·m) of each coordinate a model variant can
#: solve, by the coordinate's name (OpenSim Rajagopal names without the side suffix).
COORDINATE_FIELDS = {
    "hip_flexion": ("hip_flexion_rad", "hip_flexion_speed_rad_s", "hip_moment_nm"),
    "knee_angle": ("knee_angle_rad", "knee_angle_speed_rad_s", "knee_moment_nm"),
    "ankle_angle": ("ankle_angle_rad", "ankle_angle_speed_rad_s", "ankle_moment_nm"),
    "hip_adduction": ("hip_adduction_rad", "hip_adduction_speed_rad_s", "hip_adduction_moment_nm"),
    "hip_rotation": ("hip_rotation_rad", "hip_rotation_speed_rad_s", "hip_rotation_moment_nm"),
}


@dataclass(frozen=True)
class Trial:
    """One gait cycle of one trial, on a uniform periodic gait-% grid.

    Arrays all have shape (n_frames,), sampled at ``gait_pct`` = 100·k/n_frames, k = 0…n−1
    (% gait cycle, 0 = primary-leg heel strike; 100 % is frame 0 again: the cycle is periodic).
    Angles follow OpenSim Rajagopal conventions: hip_flexion positive in flexion, knee_angle
    positive in flexion. Moments are net joint moments (generalized forces) in N·m, not per kg,
    positive in the flexion direction of the coordinate.
    """

    subject_id: str
    trial: int
    condition: str
    body_mass_kg: float
    cycle_duration_s: float
    toe_off_pct: float          #: primary-leg toe-off, % gait cycle
    toe_off_estimated: bool     #: True where the source's events were unusable and it was estimated
    primary_leg: str
    gait_pct: np.ndarray        #: % gait cycle
    hip_flexion_rad: np.ndarray
    knee_angle_rad: np.ndarray
    hip_flexion_speed_rad_s: np.ndarray
    knee_angle_speed_rad_s: np.ndarray
    hip_moment_nm: np.ndarray
    knee_moment_nm: np.ndarray
    source: str = ""            #: file(s) the trial came from
    notes: tuple[str, ...] = field(default_factory=tuple)  #: processing notes (e.g. estimated toe-off)
    #: Load carried on the torso (kg), 0 when unloaded: bonab2021 loaded trials carry ≈ 38 kg
    #: (``mass_in_source_kg − body_mass_kg``). Weight on the feet = (body mass + load)·g.
    carried_load_kg: float = 0.0
    #: Measured ground reaction force on the primary leg's foot (n_frames, 3) N, OpenSim ground
    #: axes (x forward = walking direction, y up, z to the right), or None when the data has
    #: none (the solver then estimates it, :mod:`exopareto.datasets.grf`).
    grf_n: np.ndarray | None = None
    #: OpenSim ExternalLoads ``.xml`` whose measured walking GRF is the template of the GRF estimate
    #: when ``grf_n`` is None (:func:`exopareto.datasets.grf.estimate_grf`); set by the importer
    #: from the data folder (:func:`exopareto.datasets.grf.template_path_for`), so it travels with
    #: the trial to every worker. "" = :func:`exopareto.datasets.grf.default_template_path`.
    grf_template_path: str = ""
    #: Ankle (talocrural) angle (rad, dorsiflexion positive), its speed (rad/s) and net moment
    #: (N·m, dorsiflexion positive: stance plantarflexion < 0), OpenSim's convention; None when
    #: the data has no ankle (the ankle model variant then estimates it,
    #: :mod:`exopareto.datasets.ankle`).
    ankle_angle_rad: np.ndarray | None = None
    ankle_angle_speed_rad_s: np.ndarray | None = None
    ankle_moment_nm: np.ndarray | None = None
    #: 'measured' (from the data) or 'estimated' (:func:`exopareto.datasets.ankle.with_estimated_ankle`); '' = none
    ankle_source: str = ""
    #: Frontal- and transverse-plane hip: adduction angle (rad, adduction positive) and internal
    #: rotation angle (rad, internal rotation positive), their speeds (rad/s) and net moments (N·m,
    #: positive in the coordinate's positive direction: stance abduction moment < 0), OpenSim's
    #: convention (Rajagopal ``hip_adduction_<side>``, ``hip_rotation_<side>``); None when the data
    #: has none (the frontal-hip model variant then estimates them, :mod:`exopareto.datasets.hip_frontal`).
    hip_adduction_rad: np.ndarray | None = None
    hip_adduction_speed_rad_s: np.ndarray | None = None
    hip_adduction_moment_nm: np.ndarray | None = None
    hip_rotation_rad: np.ndarray | None = None
    hip_rotation_speed_rad_s: np.ndarray | None = None
    hip_rotation_moment_nm: np.ndarray | None = None
    #: 'measured' (from the data) or 'estimated' (:func:`exopareto.datasets.hip_frontal.with_estimated_frontal_hip`); '' = none
    frontal_hip_source: str = ""
    #: Measured unassisted gross metabolic rate of the trial (W/kg of body mass, indirect
    #: calorimetry), when the user supplies one (:mod:`exopareto.datasets.measured`): then the
    #: whole-body denominator of every % reduction (docs/metabolics.md); None = not measured.
    measured_metabolic_w_per_kg: float | None = None

    def coordinate(self, name: str) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None]:
        """(angle rad, speed rad/s, net moment N·m) of the solved coordinate ``name`` (one of
        :data:`COORDINATE_FIELDS`); None entries when the trial lacks that coordinate."""
        try:
            fields = COORDINATE_FIELDS[name]
        except KeyError:
            raise ValueError(f"unknown coordinate {name!r}; known: {', '.join(COORDINATE_FIELDS)}") from None
        return tuple(getattr(self, f) for f in fields)

    @property
    def key(self) -> tuple[str, int, str]:
        return (self.subject_id, self.trial, self.condition)

    @property
    def n_frames(self) -> int:
        return int(self.gait_pct.shape[0])

    @property
    def time_s(self) -> np.ndarray:
        """Time since the cycle's heel strike, s (gait_pct / 100 · cycle_duration_s)."""
        return self.gait_pct / 100.0 * self.cycle_duration_s

    @property
    def stance_fraction(self) -> float:
        """Stance phase as a fraction of the cycle (toe_off_pct / 100)."""
        return self.toe_off_pct / 100.0
