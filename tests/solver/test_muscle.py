"""Tests of solver.muscle: muscle masses, slow-twitch fractions, MuJoCo force–length curve,
the published Rajagopal (2016) fibre lengths.

Unit tests use synthetic numbers written in the test (said so where used). The published
fibre-length table is checked against the published model file itself (``Rajagopal2016.osim``
of the OpenSim Rajagopal walking example, read at test time); the model tests use MyoLeg
through ``exopareto.solver.model`` on real bonab2021 gait.
"""

from __future__ import annotations

import numpy as np
import pytest

from exopareto.datasets.errors import DataError
from exopareto.solver.muscle import (
    DEFAULT_SLOW_TWITCH_FRACTION,
    MUSCLE_DENSITY_KG_M3,
    RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M,
    RAJAGOPAL2016_SPECIFIC_TENSION_PA,
    SLOW_TWITCH_FRACTION,
    SLOW_TWITCH_SOURCE,
    SPECIFIC_TENSION_PA,
    mujoco_active_force_length,
    muscle_mass_kg,
    rajagopal_optimal_fiber_length_m,
    slow_twitch_fraction,
)

MYOLEG_RIGHT_LEG = (
    "addbrev addlong addmagDist addmagIsch addmagMid addmagProx bflh bfsh edl ehl fdl fhl gaslat "
    "gasmed glmax1 glmax2 glmax3 glmed1 glmed2 glmed3 glmin1 glmin2 glmin3 grac iliacus perbrev "
    "perlong piri psoas recfem sart semimem semiten soleus tfl tibant tibpost vasint vaslat vasmed"
).split()


def test_probe_defaults():
    # OpenSim Umberger2010MuscleMetabolicsProbe_MetabolicMuscleParameter::constructProperties
    assert SPECIFIC_TENSION_PA == 0.25e6
    assert MUSCLE_DENSITY_KG_M3 == 1059.7


def test_vastus_lateralis_mass_by_hand():
    # Rajagopal et al. 2016, vastus lateralis: F0 = 5148.9 N, L_opt = 0.0994 m.
    # PCSA = 5148.9 / 0.25e6 = 0.0205956 m²; volume = 0.0205956 · 0.0994 = 0.00204720 m³;
    # mass = 0.00204720 · 1059.7 = 2.16942 kg (≈ 2.2 kg).
    m = muscle_mass_kg(5148.9, 0.0994)
    assert m == pytest.approx(2.16942, rel=1e-5)
    assert 2.0 < m < 2.4


def test_mass_scales_linearly_and_with_parameters():
    f0 = np.array([1000.0, 2000.0, 4000.0])
    l0 = np.array([0.1, 0.1, 0.05])
    m = muscle_mass_kg(f0, l0)
    # 1000 / 0.25e6 · 1059.7 · 0.1 = 0.42388 kg; doubling F0 doubles mass; 4000 N & 0.05 m ≡ 2000 N & 0.1 m
    np.testing.assert_allclose(m, [0.42388, 0.84776, 0.84776], rtol=1e-12)
    # higher specific tension → smaller PCSA → lighter muscle
    assert muscle_mass_kg(1000.0, 0.1, specific_tension_pa=0.5e6) == pytest.approx(0.21194)
    assert muscle_mass_kg(1000.0, 0.1, density_kg_m3=1000.0) == pytest.approx(0.4)


@pytest.mark.parametrize("f0,l0,field", [(-1.0, 0.1, "max_isometric_force_n"),
                                         (1000.0, 0.0, "optimal_fiber_length_m"),
                                         (np.nan, 0.1, "max_isometric_force_n")])
def test_mass_rejects_bad_input(f0, l0, field):
    with pytest.raises(DataError, match=field):
        muscle_mass_kg(f0, l0)


def test_slow_twitch_table_covers_all_myoleg_muscles_with_sources():
    assert set(SLOW_TWITCH_FRACTION) == set(MYOLEG_RIGHT_LEG)
    assert set(SLOW_TWITCH_SOURCE) == set(MYOLEG_RIGHT_LEG)
    for name, value in SLOW_TWITCH_FRACTION.items():
        assert 0.0 < value < 1.0
        src = SLOW_TWITCH_SOURCE[name]
        assert "Uchida" in src
        # every OpenSim-default 0.5 is labelled as "no measured value"; every other value is measured
        assert (value == DEFAULT_SLOW_TWITCH_FRACTION) == ("no measured value" in src), name
    assert DEFAULT_SLOW_TWITCH_FRACTION == 0.5   # OpenSim ratio_slow_twitch_fibers default


def test_slow_twitch_physiology():
    st = SLOW_TWITCH_FRACTION
    # soleus is the classic slow (postural) muscle; rectus femoris among the fastest thigh muscles
    assert st["soleus"] == max(st.values())
    assert st["recfem"] < min(st["vasint"], st["vaslat"], st["vasmed"])
    # one value per anatomical muscle across its bundles
    assert st["glmax1"] == st["glmax2"] == st["glmax3"]
    assert st["addmagDist"] == st["addmagIsch"] == st["addmagMid"] == st["addmagProx"]


def test_slow_twitch_fraction_lookup_and_errors():
    np.testing.assert_allclose(slow_twitch_fraction(["vasint", "recfem_r", "soleus_l"]),
                               [0.543, 0.3865, 0.803])
    with pytest.raises(DataError, match=r"field muscle, row 1.*unknown muscle 'quadfem'"):
        slow_twitch_fraction(["vasint", "quadfem"])
    with pytest.raises(DataError, match="single string"):
        slow_twitch_fraction("vasint")


def test_mujoco_force_length_curve_points():
    # MuJoCo's piecewise-quadratic FL curve: 0 at lmin and lmax, 0.5 at (lmin+1)/2 and (1+lmax)/2,
    # 1 at l̃ = 1. With lmin = 0.5, lmax = 1.6: 0.5 at 0.75 and 1.3.
    lt = np.array([[0.4, 0.5, 0.75, 1.0, 1.3, 1.6, 1.7]])
    np.testing.assert_allclose(mujoco_active_force_length(lt, 0.5, 1.6),
                               [[0, 0, 0.5, 1.0, 0.5, 0, 0]], atol=1e-12)
    # quadratic between: at l̃ = 0.875 (halfway 0.75→1) f = 1 − 0.5·0.5² = 0.875
    assert mujoco_active_force_length(0.875, 0.5, 1.6) == pytest.approx(0.875)
    # per-muscle lmin/lmax broadcast over frames
    f = mujoco_active_force_length(np.full((3, 2), 0.75), np.array([0.5, 0.2]), np.array([1.6, 2.0]))
    assert f.shape == (3, 2) and np.all(f[:, 0] == pytest.approx(0.5)) and np.all(f[:, 1] > 0.5)


def test_hip_knee_variant_muscle_mass_fraction_of_body():
    """Both legs' modelled muscles (sagittal_hk) vs a 75 kg body.

    Janssen et al. (2000, J Appl Physiol 89:81–88, whole-body MRI of 468 adults): skeletal muscle
    is 38.4 % (men) / 30.6 % (women) of body mass, a little over half of it in the lower body →
    lower-limb muscle ≈ 15–21 % of body mass. sagittal_hk holds the hip- and
    knee-crossing muscles only (no shank muscles), so a plausible share is 8–22 %.

    MyoLeg's F0 come from Rajagopal (2016), who computed F0 = σ·volume/L_opt with σ = 60 N/cm².
    Masses are plausible only with that σ (with MuJoCo's L0 or the published L_opt); the probe
    default σ = 25 N/cm² makes every muscle 2.4× heavier — the test pins that consequence.
    """
    from exopareto.solver.model import get_model

    model = get_model("sagittal_hk")
    f0 = np.asarray(model.max_isometric_force_n)
    names = list(model.muscles)
    published = rajagopal_optimal_fiber_length_m(names)
    l0 = np.asarray(model.optimal_fiber_length_m)
    body = 75.0
    frac_pub = 2 * muscle_mass_kg(f0, published, RAJAGOPAL2016_SPECIFIC_TENSION_PA).sum() / body
    frac_l0 = 2 * muscle_mass_kg(f0, l0, RAJAGOPAL2016_SPECIFIC_TENSION_PA).sum() / body
    frac_default = 2 * muscle_mass_kg(f0, l0).sum() / body
    assert 0.08 < frac_pub < 0.22, f"published L_opt, σ = 0.6 MPa: {100 * frac_pub:.1f} %"
    assert 0.08 < frac_l0 < 0.22, f"MuJoCo L0, σ = 0.6 MPa: {100 * frac_l0:.1f} %"
    assert frac_default == pytest.approx(frac_l0 * 0.6 / 0.25)
    assert frac_default > 0.3, "probe-default σ overestimates the Rajagopal-derived masses"
    # MuJoCo's L0 is never shorter than the published fibre length (it includes the stretch the
    # rigid tendon cannot take up)
    assert np.all(l0 >= published - 1e-3)
    # every modelled muscle has a slow-twitch value from the table
    assert slow_twitch_fraction(names).shape == (len(names),)
    # the vastus lateralis is the heaviest hip/knee muscle (Handsfield et al. 2014)
    m = muscle_mass_kg(f0, published, RAJAGOPAL2016_SPECIFIC_TENSION_PA)
    if "vaslat" in names:
        assert names[int(np.argmax(m))] == "vaslat"


def test_published_fibre_lengths_match_rajagopal2016_osim(rajagopal2016_osim_fibre_lengths):
    """Independent source: every entry of the typed table equals ``<optimal_fiber_length>`` of
    the right-leg Millard2012EquilibriumMuscle of the same name in the published model file
    (Rajagopal et al. 2016, IEEE Trans Biomed Eng 63:2068–2079; ``Rajagopal2016.osim``)."""
    osim = rajagopal2016_osim_fibre_lengths
    assert set(RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M) <= set(osim)
    for name, value in RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M.items():
        assert value == pytest.approx(osim[name], abs=1e-12), name


def test_published_fibre_lengths_table():
    assert set(RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M) == set(MYOLEG_RIGHT_LEG)
    np.testing.assert_allclose(rajagopal_optimal_fiber_length_m(["vaslat_r", "sart"]), [0.0994, 0.403])
    with pytest.raises(DataError, match="row 0"):
        rajagopal_optimal_fiber_length_m(["nope"])
    # sartorius is the longest-fibred muscle of the leg, soleus among the shortest (pennate)
    L = RAJAGOPAL2016_OPTIMAL_FIBER_LENGTH_M
    assert max(L, key=L.get) == "sart"
    assert L["soleus"] < 0.05


def test_force_length_helper_matches_model_on_real_gait(data_dir, rajagopal2016_osim_fibre_lengths):
    """Real data (subject 05, noload, trial 1): f_L from :func:`mujoco_active_force_length` with
    each muscle's MuJoCo lmin/lmax equals the model's zero-velocity active force / F0, the two
    documented ways of getting the probe's F_iso; and the model's published fibre lengths are
    those of the published model file (Rajagopal2016.osim), muscle by muscle."""
    from exopareto.datasets import bonab2021
    from exopareto.solver.model import get_model

    trial = next(t for t in bonab2021.load_trials(data_dir, n_frames=50)
                 if t.condition == "noload" and t.subject_id == "05" and t.trial == 1)
    model = get_model("sagittal_hk")
    still = np.zeros_like(trial.hip_flexion_rad)
    g0 = model.geometry(trial.hip_flexion_rad, trial.knee_angle_rad, still, still)
    lmin, lmax = model.gainprm[:, 4], model.gainprm[:, 5]
    ours = mujoco_active_force_length(g0.norm_fiber_length, lmin, lmax)
    np.testing.assert_allclose(ours, g0.active_force_n / model.max_isometric_force_n,
                               rtol=1e-9, atol=1e-12)
    assert np.all((ours >= 0) & (ours <= 1))
    osim = rajagopal2016_osim_fibre_lengths
    np.testing.assert_allclose(model.published_optimal_fiber_length_m,
                               [osim[n] for n in model.muscles], rtol=0, atol=1e-12)
