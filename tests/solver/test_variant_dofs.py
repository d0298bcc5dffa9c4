"""Variants with more solved coordinates than hip + knee (``sagittal_hka``: + ankle_angle) in the
dynamic mode and the joint reactions, on REAL frames (trial 05/1 noload of the study data, its ankle
estimated by exopareto.datasets.ankle; 50 collocation nodes). Independent of DEFAULT_VARIANT.

- dynamic mode (rigid-tendon collocation): the ankle moment balances at every node to 1e-6 N·m,
  recomputed here in numpy from the solved activations; the ankle reserve stays small;
- separability: with the gastrocnemii removed no muscle crosses both the knee and the ankle, so
  the 3-coordinate problem splits into hip–knee and ankle parts: its hip–knee muscles' solution
  equals the sagittal_hk solve (the default variant before the ankle) on the same frames;
- with every ankle-crossing muscle and the ankle coordinate removed the geometry *is* sagittal_hk's;
- joint reactions: a muscle with both ends distal to the knee (soleus, tibialis anterior) loads
  neither the knee nor the hip nor the patella; the gastrocnemii (femur → calcaneus) compress the
  knee and leave the hip and patella alone; the solved unassisted knee compression includes them.
"""

import numpy as np
import pytest

from exopareto.datasets import bonab2021
from exopareto.solver import devices
from exopareto.solver import reactions as R
from exopareto.solver.dynamic_opt import solve_cycle
from exopareto.solver.grid import UNASSISTED
from exopareto.solver.model import VARIANTS, get_model
from exopareto.solver.simulate import (SolverOptions, coordinate_arrays, coordinate_maps, model_inputs,
                                       simulate_trial, trial_geometry)

ANKLE = "sagittal_hka"
HK = "sagittal_hk"
N = 50
GASTROCNEMII = ("gaslat", "gasmed")


@pytest.fixture(scope="module")
def case(data_dir):
    pytest.importorskip("casadi")
    (raw,) = bonab2021.load_trials(data_dir, n_frames=N, keys=[("05", 1, "noload")])
    model = get_model(ANKLE)
    trial, args, kw = model_inputs(raw, ANKLE)
    assert trial.ankle_source == "estimated"
    geo = model.geometry(*args, **kw)
    M = coordinate_arrays(trial, model.dofs)[2]
    return raw, trial, model, geo, M


def test_dynamic_mode_balances_the_ankle_on_real_frames(case):
    _, trial, model, geo, M = case
    assert model.dofs == ("hip_flexion", "knee_angle", "ankle_angle")
    A = coordinate_maps(devices.actuator_jacobian("bi")[None], model.dofs)[0]      # (2, 3), ankle column 0
    assert np.all(A[:, 2] == 0)
    cb = np.array([0.04, 0.03])                                                    # 40 / 30 N·m at F_opt 1000
    sol = solve_cycle(geo.moment_arm_m, geo.active_force_n, geo.passive_force_n, M, A, cb,
                      cycle_duration_s=trial.cycle_duration_s, n_nodes=N)
    assert sol.converged.all(), sol.solver_status
    assert sol.activation.shape == (N, len(model.muscles)) and sol.reserve_nm.shape == (N, 3)
    # moment balance recomputed here, per coordinate (ankle: no device term)
    muscles = np.einsum("ni,nij->nj", sol.activation * geo.active_force_n + geo.passive_force_n, geo.moment_arm_m)
    err = muscles + 1000.0 * sol.control @ A + sol.reserve_nm - M
    assert np.abs(err).max() < 1e-6
    peak_ankle = np.abs(M[:, 2]).max()
    assert peak_ankle > 50.0                       # a real push-off moment (N·m), not a vacuous zero
    assert np.abs(sol.reserve_nm[:, 2]).max() < 0.01 * peak_ankle
    assert np.all(np.abs(1000.0 * sol.control) <= np.array([40.0, 30.0]) + 1e-9)
    # the ankle's plantarflexors carry the push-off moment (ankle moment < 0: plantarflexion)
    i_push = int(np.argmin(M[:, 2]))
    plantar = [model.muscles.index(n) for n in ("soleus", "gasmed", "gaslat")]
    assert sol.activation[i_push, plantar].min() > 0.05


def test_without_the_gastrocnemii_the_problem_splits_into_the_hip_knee_solve(case):
    """Ankle-only muscles have no hip/knee moment arm, hip/knee muscles no ankle moment arm: with the
    gastrocnemii removed the dynamic problem separates, so its hip–knee part equals sagittal_hk's
    dynamic solve of the same frames (unassisted and with the ideal mono device). With the linear
    activation model the collocation problem is a convex QP (unique optimum), so the two solves
    must agree to solver tolerance; the smoothed Thelen model is non-convex and may end in another
    local optimum of either problem."""
    raw, trial, model, geo, M = case
    hk = get_model(HK)
    keep = [i for i, n in enumerate(model.muscles) if n not in GASTROCNEMII]
    hk_idx = [model.muscles.index(n) for n in hk.muscles]
    ankle_only = [i for i in keep if i not in hk_idx]
    assert len(ankle_only) == 9 and len(hk_idx) == 29
    R3 = geo.moment_arm_m
    assert np.abs(R3[:, ankle_only, :2]).max() < 1e-12 and np.abs(R3[:, hk_idx, 2]).max() < 1e-12
    g2 = hk.geometry(raw.hip_flexion_rad, raw.knee_angle_rad, raw.hip_flexion_speed_rad_s, raw.knee_angle_speed_rad_s)
    # the hip–knee muscles' geometry does not depend on the ankle angle
    for name in ("moment_arm_m", "active_force_n", "passive_force_n"):
        a = getattr(geo, name)[:, hk_idx]
        np.testing.assert_allclose(a[..., :2] if a.ndim == 3 else a, getattr(g2, name), rtol=0, atol=1e-9)
    M2 = coordinate_arrays(raw, hk.dofs)[2]
    for A2 in (None, devices.actuator_jacobian("mono")):
        A3 = None if A2 is None else coordinate_maps(A2[None], model.dofs)[0]
        three = solve_cycle(R3[:, keep], geo.active_force_n[:, keep], geo.passive_force_n[:, keep], M, A3,
                            cycle_duration_s=trial.cycle_duration_s, n_nodes=N, activation_model="linear")
        two = solve_cycle(g2.moment_arm_m, g2.active_force_n, g2.passive_force_n, M2, A2,
                          cycle_duration_s=trial.cycle_duration_s, n_nodes=N, activation_model="linear")
        assert three.converged.all() and two.converged.all()
        pos = [keep.index(i) for i in hk_idx]
        assert np.abs(three.activation[:, pos] - two.activation).max() < 1e-5
        assert np.abs(three.reserve_nm[:, :2] - two.reserve_nm).max() < 1e-4          # N·m
        if A2 is not None:
            assert np.abs(three.control - two.control).max() * 1000.0 < 1e-3          # N·m


def test_ankle_muscles_in_the_joint_reactions(case, data_dir):
    """Real frames, 200 per cycle: unit tensions of single muscles through the path geometry of the
    ankle variant (the foot follows the estimated ankle angle)."""
    (raw,) = bonab2021.load_trials(data_dir, n_frames=200, keys=[("05", 1, "noload")])
    geom = trial_geometry(raw, ANKLE, joint_reactions=True).reaction
    model = get_model(ANKLE)
    hip, knee, pf = (R.JOINTS.index(j) for j in ("hip", "knee", "patellofemoral"))
    pd = R.DIRECTIONS.index("proximal_distal")

    def muscle_part(name, tension_n=1000.0):
        t = np.zeros((raw.n_frames, len(model.muscles)))
        t[:, model.muscles.index(name)] = tension_n
        return R.joint_reactions(geom, t)[1][0]                                   # (n, J, 3) N

    for name in ("soleus", "tibant", "tibpost", "perlong"):                      # tibia/fibula → foot
        np.testing.assert_allclose(muscle_part(name), 0.0, atol=1e-9, err_msg=name)
    for name in GASTROCNEMII:                                                     # femur → calcaneus
        part = muscle_part(name)
        np.testing.assert_allclose(part[:, [hip, pf]], 0.0, atol=1e-9, err_msg=name)
        assert np.all(part[:, knee, pd] > 0.5 * 1000.0), name                     # compresses the knee
    # the solved unassisted forces: the gastrocnemii's share of the knee compression in late stance
    res = simulate_trial(raw, [UNASSISTED], SolverOptions(variant=ANKLE, n_frames=200))
    gi = [model.muscles.index(n) for n in GASTROCNEMII]
    t_gas = np.zeros_like(res.force_n)
    t_gas[..., gi] = res.force_n[..., gi]
    gas_knee = R.joint_reactions(geom, t_gas)[1][0, :, knee, pd]
    late = (raw.gait_pct > 0.6 * raw.toe_off_pct) & (raw.gait_pct < raw.toe_off_pct)
    total_knee = res.reaction_n[0, :, knee, pd]
    assert np.all(total_knee[late] > 0)
    assert (gas_knee[late] / total_knee[late]).max() > 0.1        # ≥ 10 % of the late-stance peak load


def test_every_variant_with_more_coordinates_starts_with_hip_and_knee():
    """The devices act on hip_flexion and knee_angle: every variant solves them (first), whatever it adds."""
    for v in VARIANTS.values():
        assert v.dofs[:2] == ("hip_flexion", "knee_angle"), v.name
