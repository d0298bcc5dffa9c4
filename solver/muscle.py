"""Per-muscle properties needed by the energetics model: mass and slow-twitch fibre fraction.

Pure functions over numpy arrays; SI units throughout (N, m, kg, Pa, kg/m³).

Sources
-------
* Muscle mass, specific tension and density: OpenSim's
  ``Umberger2010MuscleMetabolicsProbe_MetabolicMuscleParameter`` (opensim-core,
  ``OpenSim/Simulation/Model/Umberger2010MuscleMetabolicsProbe.cpp``, ``setMuscleMass()`` and
  ``constructProperties()``): ``mass = (F0 / specific_tension) · density · L_opt`` with the
  defaults ``specific_tension = 0.25e6 N/m²`` and ``density = 1059.7 kg/m³`` ("specific tension /
  density of mammalian muscle"; the header documents them the same way). The same defaults are
  used by ``Bhargava2004MuscleMetabolicsProbe``.
* Slow-twitch fractions: the table of Uchida et al. (2016) (values largely from the biopsy/autopsy
  data of Johnson et al. 1973), as transcribed for OpenSim gait2392 muscle names by Falisse
  (KULeuvenNeuromechanics/PredSim, ``PreProcessing/getSlowTwitchRatios.m``: "The data come from
  Uchida et al. (2016). We use 0.5 when no data were available.") and mapped onto the Rajagopal
  (2016) / MyoLeg muscle names (e.g. ``glut_max1..3 → glmax1..3``, ``add_mag1..3 →
  addmagDist/Isch/Mid/Prox``, ``bifemlh → bflh``) as in the 2022 update of that helper
  (``getSlowTwitchRatios_Upd.m``, I. Luis). See :data:`SLOW_TWITCH_SOURCE` for each value.

  - Uchida, T. K., Hicks, J. L., Dembia, C. L., Delp, S. L. (2016). Stretching your energetic
    budget: how tendon compliance affects the metabolic cost of running. PLoS ONE 11(3):
    e0150378.
  - Johnson, M. A., Polgar, J., Weightman, D., Appleton, D. (1973). Data on the distribution of
    fibre types in thirty-six human muscles. J Neurol Sci 18:111–129.
"""

from __future__ import annotations

from collections.abc import Iterable

from dataclasses import dataclass

import numpy as np

from exopareto.datasets.errors import DataError

#: Specific tension of mammalian muscle (Pa = N/m²): OpenSim Umberger2010 probe default
#: (``constructProperty_specific_tension(0.25e6)``).
SPECIFIC_TENSION_PA = 0.25e6
#: Density of mammalian muscle (kg/m³): OpenSim Umberger2010 probe default
#: (``constructProperty_density(1059.7)``).
MUSCLE_DENSITY_KG_M3 = 1059.7
#: Specific tension Rajagopal et al. (2016) used to turn Handsfield et al. (2014) muscle volumes into
#: F0 (60 N/cm² = 0.6e6 Pa; also the value in the ``scaleOptimalForceSubjectSpecific`` helper
#: distributed with that model). With F0 taken from a Rajagopal-derived model (MyoLeg), mass =
#: F0/σ·ρ·L_opt recovers the anatomical volume only with this σ; the probe default 0.25e6 Pa gives
#: 0.6/0.25 = 2.4× heavier muscles (see docs/metabolics.md "Muscle mass").
RAJAGOPAL2016_SPECIFIC_TENSION_PA = 0.6e6
#: OpenSim's default slow-twitch ratio (``constructProperty_ratio_slow_twitch_fibers(0.5)``),
#: used by Uchida et al. (2016) / PredSim where no measurement exists.
DEFAULT_SLOW_TWITCH_FRACTION = 0.5


def muscle_mass_kg(
    max_isometric_force_n,
    optimal_fiber_length_m,
    specific_tension_pa: float = SPECIFIC_TENSION_PA,
    density_kg_m3: float = MUSCLE_DENSITY_KG_M3,
) -> np.ndarray:
    """Muscle mass (kg) as OpenSim's Umberger2010 probe computes it.

    ``mass = F0 / σ · ρ · L_opt`` — physiological cross-sectional area (F0/σ, m²) times optimal
    fibre length (m) gives the fibre volume (m³), times density (kg/m³).

    Parameters
    ----------
    max_isometric_force_n : array (m,) — F0 (N), > 0.
    optimal_fiber_length_m : array (m,) — L_opt (m), > 0. With MyoLeg this is MuJoCo's L0 unless
        the model supplies published Rajagopal (2016) fibre lengths (see ``solver.model``).
    specific_tension_pa : σ (N/m²), default 0.25e6 (OpenSim probe default).
    density_kg_m3 : ρ (kg/m³), default 1059.7 (OpenSim probe default).

    Example: vastus lateralis of Rajagopal (2016), F0 = 5148.9 N, L_opt = 0.0994 m →
    5148.9 / 0.25e6 · 1059.7 · 0.0994 = 2.169 kg.
    """
    f0 = np.asarray(max_isometric_force_n, dtype=float)
    l0 = np.asarray(optimal_fiber_length_m, dtype=float)
    _require_positive(f0, "max_isometric_force_n")
    _require_positive(l0, "optimal_fiber_length_m")
    if not (np.isfinite(specific_tension_pa) and specific_tension_pa > 0):
        raise DataError(f"must be a positive number of N/m², got {specific_tension_pa!r}",
                        field="specific_tension_pa")
    if not (np.isfinite(density_kg_m3) and density_kg_m3 > 0):
        raise DataError(f"must be a positive number of kg/m³, got {density_kg_m3!r}",
                        field="density_kg_m3")
    try:
        f0, l0 = np.broadcast_arrays(f0, l0)
    except ValueError as exc:
        raise DataError(f"shapes {f0.shape} and {l0.shape} do not match",
                        field="optimal_fiber_length_m") from exc
    return f0 / specific_tension_pa * density_kg_m3 * l0


def _require_positive(x: np.ndarray, field: str) -> None:
    bad = ~(np.isfinite(x) & (x > 0))
    if np.any(bad):
        idx = int(np.flatnonzero(bad.ravel())[0])
        raise DataError(f"must be finite and > 0, got {x.ravel()[idx]!r}", field=field, row=idx)


# --------------------------------------------------------------------------------------------
# Slow-twitch fibre fractions (dimensionless, 0…1) for the 40 muscles of MyoLeg's right leg.
# --------------------------------------------------------------------------------------------
_UCHIDA = "Uchida et al. 2016 (via PredSim getSlowTwitchRatios.m)"
_NO_DATA = ("no measured value: 0.50 = OpenSim default, the value Uchida et al. 2016 / PredSim "
            "getSlowTwitchRatios.m use for this muscle")

#: (value, source) per MyoLeg muscle name (side suffix removed).
_SLOW_TWITCH_TABLE: dict[str, tuple[float, str]] = {
    # adductors
    "addbrev": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (add_brev)"),
    "addlong": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (add_long)"),
    "addmagDist": (0.552, f"{_UCHIDA}: add_mag 0.552"),
    "addmagIsch": (0.552, f"{_UCHIDA}: add_mag 0.552"),
    "addmagMid": (0.552, f"{_UCHIDA}: add_mag 0.552"),
    "addmagProx": (0.552, f"{_UCHIDA}: add_mag 0.552"),
    # hamstrings
    "bflh": (0.5425, f"{_UCHIDA}: bifemlh 0.5425"),
    "bfsh": (0.529, f"{_UCHIDA}: bifemsh 0.529"),
    "semimem": (0.4925, f"{_UCHIDA}: semimem 0.4925"),
    "semiten": (0.425, f"{_UCHIDA}: semiten 0.425"),
    # ankle / foot (not in the default sagittal hip–knee variant, listed for completeness)
    "edl": (0.75, f"{_UCHIDA}: ext_dig 0.75"),
    "ehl": (0.75, f"{_UCHIDA}: ext_hal 0.75"),
    "fdl": (0.60, f"{_UCHIDA}: flex_dig 0.60"),
    "fhl": (0.60, f"{_UCHIDA}: flex_hal 0.60"),
    "gaslat": (0.507, f"{_UCHIDA}: lat_gas 0.507"),
    "gasmed": (0.566, f"{_UCHIDA}: med_gas 0.566"),
    "soleus": (0.803, f"{_UCHIDA}: soleus 0.803"),
    "tibant": (0.70, f"{_UCHIDA}: tib_ant 0.70"),
    "tibpost": (0.60, f"{_UCHIDA}: tib_post 0.60"),
    "perbrev": (0.60, f"{_UCHIDA}: per_brev 0.60"),
    "perlong": (0.60, f"{_UCHIDA}: per_long 0.60"),
    # glutei
    "glmax1": (0.55, f"{_UCHIDA}: glut_max1 0.55"),
    "glmax2": (0.55, f"{_UCHIDA}: glut_max2 0.55"),
    "glmax3": (0.55, f"{_UCHIDA}: glut_max3 0.55"),
    "glmed1": (0.55, f"{_UCHIDA}: glut_med1 0.55"),
    "glmed2": (0.55, f"{_UCHIDA}: glut_med2 0.55"),
    "glmed3": (0.55, f"{_UCHIDA}: glut_med3 0.55"),
    "glmin1": (0.55, f"{_UCHIDA}: glut_min1 0.55"),
    "glmin2": (0.55, f"{_UCHIDA}: glut_min2 0.55"),
    "glmin3": (0.55, f"{_UCHIDA}: glut_min3 0.55"),
    # hip flexors and others
    "grac": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (grac)"),
    "iliacus": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (iliacus)"),
    "psoas": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (psoas)"),
    "piri": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (peri)"),
    "sart": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (sar)"),
    "tfl": (DEFAULT_SLOW_TWITCH_FRACTION, f"{_NO_DATA} (tfl)"),
    # quadriceps
    "recfem": (0.3865, f"{_UCHIDA}: rect_fem 0.3865"),
    "vasint": (0.543, f"{_UCHIDA}: vas_int 0.543"),
    "vaslat": (0.455, f"{_UCHIDA}: vas_lat 0.455"),
    "vasmed": (0.503, f"{_UCHIDA}: vas_med 0.503"),
}

#: Slow-twitch fibre fraction per MyoLeg muscle name (no side suffix). Dimensionless, 0…1.
SLOW_TWITCH_FRACTION: dict[str, float] = {k: v for k, (v, _) in _SLOW_TWITCH_TABLE.items()}
#: Literature source of every value in :data:`SLOW_TWITCH_FRACTION`.
SLOW_TWITCH_SOURCE: dict[str, str] = {k: s for k, (_, s) in _SLOW_TWITCH_TABLE.items()}


def _strip_side(name: str) -> str:
    for suffix in ("_r", "_l"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def slow_twitch_fraction(names: Iterable[str]) -> np.ndarray:
    """Slow-twitch fibre fraction (0…1) for each muscle name, in order.

    Names are MyoLeg/Rajagopal names without side suffix ('vasint'); a trailing '_r' or '_l' is
    accepted and ignored. An unknown name raises :class:`DataError` naming the muscle and its
    position (``row``) in ``names``.
    """
    return _lookup(SLOW_TWITCH_FRACTION, names, "slow-twitch fraction",
                   f"; known muscles are {', '.join(sorted(SLOW_TWITCH_FRACTION))}")


def _lookup(table: dict[str, float], names: Iterable[str], what: str, hint: str = "") -> np.ndarray:
    """Values of ``table`` for muscle names (side suffix ignored); DataError names the unknown one."""
    if isinstance(names, str):
        raise DataError("expected a sequence of muscle names, got a single string",
                        field="muscle")
    out = []
    for i, name in enumerate(names):
        key = _strip_side(str(name))
        if key not in table:
            raise DataError(f"unknown muscle {name!r}: no {what}{hint}", field="muscle", row=i)
        out.append(table[key])
    return np.asarray(out, dtype=float)


def mujoco_active_force_length(norm_fiber_length, lmin, lmax) -> np.ndarray:
    """MuJoCo's active force–length multiplier f_L(l̃) (dimensionless, peak 1 at l̃ = 1).

    Evaluated with MuJoCo's own muscle function ``mujoco.mju_muscleGain`` at zero velocity
    (where its force–velocity factor is exactly 1) with unit peak force, a unit length range and
    ``range = (0, 1)`` so that MuJoCo's normalised length equals ``norm_fiber_length``. ``lmin``
    and ``lmax`` are the muscle's ``gainprm[4]`` and ``gainprm[5]`` (per muscle in MyoLeg). This
    is the ``F_iso`` the Umberger probe uses (OpenSim ``getActiveForceLengthMultiplier``).

    Shapes: ``norm_fiber_length`` (n, m) or (m,); ``lmin``, ``lmax`` broadcastable to it.
    Equivalent and cheaper when a :class:`~solver.model.MuscleModel` is at hand:
    ``geometry(q, q̇ = 0).active_force_n / max_isometric_force_n``.
    """
    import mujoco  # local: keep importing this module light

    lt = np.asarray(norm_fiber_length, dtype=float)
    lo, hi = np.broadcast_arrays(np.asarray(lmin, dtype=float), np.asarray(lmax, dtype=float))
    lt, lo, hi = np.broadcast_arrays(lt, lo, hi)
    if np.any(~np.isfinite(lt)):
        raise DataError("must be finite", field="norm_fiber_length")
    if np.any(~(lo < 1.0)) or np.any(~(hi > 1.0)):
        raise DataError("MuJoCo requires lmin < 1 < lmax", field="lmin/lmax")
    lengthrange = np.array([0.0, 1.0])
    out = np.empty(lt.shape)
    prm = np.zeros(9)
    prm[:3] = (0.0, 1.0, 1.0)          # range = (0, 1), force = 1 N
    prm[3] = 1.0                        # scale (unused when force > 0)
    prm[6:9] = (10.0, 1.3, 1.2)         # vmax, fpmax, fvmax: irrelevant at zero velocity
    for idx in np.ndindex(lt.shape):
        prm[4], prm[5] = lo[idx], hi[idx]
        out[idx] = -mujoco.mju_muscleGain(float(lt[idx]), 0.0, lengthrange, 1.0, prm)
    return out


#: Published optimal fibre lengths (m) of the Rajagopal et al. (2016) model (``Rajagopal2015.osim``,
#: SimTK project full_body, right leg; the "was" column of a public change log of the
#: RajagopalLaiUhlrich2023 model update, GitHub code index); every entry equals the
#: ``<optimal_fiber_length>`` of the same right-leg muscle in the published ``Rajagopal2016.osim``
#: (OpenSim's Rajagopal walking example; tests/solver/test_muscle.py reads that file). 19 of the
#: 29 hip–knee muscles have exactly these values as MyoLeg's MuJoCo L0; the vasti, rectus femoris, semimembranosus, biceps
#: long head, TFL, piriformis, glmax3 and glmin2/3 differ (MuJoCo L0 up to 2.4× longer).
RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M: dict[str, float] = {
    "addbrev": 0.1031, "addlong": 0.1082, "addmagDist": 0.1772, "addmagIsch": 0.1562,
    "addmagMid": 0.1377, "addmagProx": 0.1056, "bflh": 0.0976, "bfsh": 0.1103, "edl": 0.0693,
    "ehl": 0.0748, "fdl": 0.0446, "fhl": 0.0527, "gaslat": 0.0588, "gasmed": 0.051,
    "glmax1": 0.147, "glmax2": 0.157, "glmax3": 0.167, "glmed1": 0.073, "glmed2": 0.073,
    "glmed3": 0.073, "glmin1": 0.068, "glmin2": 0.056, "glmin3": 0.038, "grac": 0.2278,
    "iliacus": 0.1066, "perbrev": 0.0454, "perlong": 0.0508, "piri": 0.026, "psoas": 0.1169,
    "recfem": 0.0759, "sart": 0.403, "semimem": 0.069, "semiten": 0.193, "soleus": 0.044,
    "tfl": 0.095, "tibant": 0.0683, "tibpost": 0.0378, "vasint": 0.0993, "vaslat": 0.0994,
    "vasmed": 0.0968,
}


def rajagopal_optimal_fiber_length_m(names: Iterable[str]) -> np.ndarray:
    """Published Rajagopal (2016) optimal fibre length (m) for each muscle name, in order.

    Same name rules and errors as :func:`slow_twitch_fraction`.
    """
    return _lookup(RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M, names, "published optimal fibre length")


# --------------------------------------------------------------------------------------------
# Fibre damping (Millard et al. 2013; OpenSim Millard2012EquilibriumMuscle)
# --------------------------------------------------------------------------------------------
#: Fibre damping coefficient d (dimensionless) of OpenSim's Millard2012EquilibriumMuscle
#: (``constructProperty_fiber_damping(0.1)`` in opensim-core
#: ``OpenSim/Actuators/Millard2012EquilibriumMuscle.cpp``; Millard, Uchida, Seth, Delp 2013, "Flexing
#: computational muscle: modeling and simulation of musculotendon dynamics", J Biomech Eng 135:021005,
#: who add the damper "to the fiber" with β = 0.1 in their damped equilibrium model). It is the
#: value of every muscle of the shared OpenSim example and of the Rajagopal-family models CMC is run
#: on. MuJoCo's muscles (MyoLeg) have no fibre damper: the MyoLeg solve uses this d when damping is
#: switched on (SolverOptions.fiber_damping = 'millard'; docs/solver.md "Fibre damping").
MILLARD2012_FIBER_DAMPING = 0.1


def fiber_damping_force_n(damping, max_isometric_force_n, fiber_velocity_l0_per_s,
                          max_contraction_velocity_l0_per_s, cos_pennation=1.0) -> np.ndarray:
    """Fibre damping force along the tendon (N), as Millard2012EquilibriumMuscle defines it.

    ``F_damp = d · F0 · ṽ · cos α`` with ṽ = v_fibre / (v_max · L_opt) the normalised fibre velocity
    (dimensionless, lengthening > 0): with the fibre velocity given in L_opt/s, ṽ =
    ``fiber_velocity_l0_per_s / max_contraction_velocity_l0_per_s``. It is activation-independent
    (like the passive elastic force), resists lengthening (F_damp > 0, tension) and shortening
    (F_damp < 0), and dissipates ``F_damp · v_fibre ≥ 0`` (see :func:`fiber_damping_power_w`).

    Parameters
    ----------
    damping : d per muscle (m,) or a scalar, ≥ 0 (0 = no damper).
    max_isometric_force_n : F0 (m,) N.
    fiber_velocity_l0_per_s : fibre velocity (n, m) or (m,) in optimal fibre lengths per second.
    max_contraction_velocity_l0_per_s : v_max (m,) or scalar, L_opt/s (Millard and MyoLeg: 10).
    cos_pennation : cos α (n, m) or scalar (1 for MuJoCo's unpennated muscles).

    Example: d = 0.1, F0 = 1000 N, v = 2 L_opt/s, v_max = 10 L_opt/s, α = 0 → 0.1 · 1000 · 0.2 = 20 N.
    """
    d = np.asarray(damping, float)
    if np.any(~np.isfinite(d)) or np.any(d < 0):
        raise DataError(f"fibre damping must be finite and ≥ 0, got {d!r}", field="fiber_damping")
    vmax = np.asarray(max_contraction_velocity_l0_per_s, float)
    _require_positive(np.atleast_1d(vmax), "max_contraction_velocity_l0_per_s")
    v = np.asarray(fiber_velocity_l0_per_s, float)
    return d * np.asarray(max_isometric_force_n, float) * (v / vmax) * np.asarray(cos_pennation, float)


def fiber_damping_power_w(damping_force_n, fiber_velocity_l0_per_s, optimal_fiber_length_m,
                          cos_pennation=1.0) -> np.ndarray:
    """Power the fibre dampers dissipate (W, ≥ 0): F_damp/cos α · v_fibre, v_fibre in m/s."""
    f_fibre = np.asarray(damping_force_n, float) / np.asarray(cos_pennation, float)
    return f_fibre * np.asarray(fiber_velocity_l0_per_s, float) * np.asarray(optimal_fiber_length_m, float)


# Defined here (not in solver.model) so that solver.opensim_model can use it without importing the
# MyoLeg model module, which builds OpenSim-force variants through solver.opensim_model.
@dataclass(frozen=True)
class MuscleGeometry:
    """Per-frame muscle geometry and force capacity; arrays (n_frames, n_muscles) unless noted.

    - ``length_m``: musculotendon length (MuJoCo ``actuator_length``).
    - ``velocity_m_s``: musculotendon lengthening velocity Σ_j (dL/dq_j)·q̇_j (lengthening > 0).
    - ``moment_arm_m`` (n, m, j): [..., 0] about hip_flexion, [..., 1] about knee_angle and, in the
      ankle variant (j = 3), [..., 2] about ankle_angle, in the frontal-hip variant (j = 5) also
      [..., 3] about hip_adduction and [..., 4] about hip_rotation; OpenSim sign r = −dL/dq (positive
      = tension produces a moment in the coordinate's positive direction: flexion, dorsiflexion,
      adduction, internal rotation).
    - ``norm_fiber_length``: MuJoCo's normalised length l̃ = range₀ + (L − lengthrange₀)/L0.
    - ``norm_fiber_velocity``: velocity in L0/s (rigid tendon: fibre velocity = MTU velocity).
    - ``active_force_n``: tension per unit activation, F0·f_L(l̃)·f_V(ṽ) ≥ 0.
    - ``passive_force_n``: passive tension ≥ 0 (activation-independent).
    """

    length_m: np.ndarray
    velocity_m_s: np.ndarray
    moment_arm_m: np.ndarray
    norm_fiber_length: np.ndarray
    norm_fiber_velocity: np.ndarray
    active_force_n: np.ndarray
    passive_force_n: np.ndarray
