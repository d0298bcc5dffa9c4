"""The per-frame assisted-CMC QP. Synthetic moment arms/forces/moments are generated inside the
tests (random but physiological magnitudes) to check optimality against an independent solver,
KKT conditions and bounds; the same solver is exercised on the real data in test_solver_real.py."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from exopareto.solver.static_opt import objective, solve_frames

BI = np.array([[1.0, 0.0], [1.0, -1.0]])


def _problem(n=300, m=25, seed=0):
    rng = np.random.default_rng(seed)
    R = rng.normal(0, 0.04, (n, m, 2))
    fa = rng.uniform(200, 3000, (n, m))
    fp = rng.uniform(0, 50, (n, m))
    M = rng.normal(0, 60, (n, 2))
    return R, fa, fp, M


def _reference(R, fa, fp, M, amap, cb, i, r_opt=1.0, f_opt=1000.0, amin=0.01):
    """Independent solution: eliminate the free reserves, r = d − B x, and solve the bounded
    least-squares problem min ||x||² + ||(d − Bx)/r_opt||² with scipy's BVLS."""
    m = R.shape[1]
    Bm = (R[i] * fa[i][:, None]).T
    d = M[i] - R[i].T @ fp[i]
    cols, lo, hi = [Bm], [np.full(m, amin)], [np.ones(m)]
    if amap is not None:
        cols.append(f_opt * amap.T)
        lo.append(-cb)
        hi.append(cb)
    B = np.concatenate(cols, 1)
    nv = B.shape[1]
    C = np.vstack([np.eye(nv), B / r_opt])
    e = np.concatenate([np.zeros(nv), d / r_opt])
    return lsq_linear(C, e, bounds=(np.concatenate(lo), np.concatenate(hi)), method="bvls", tol=1e-14)


@pytest.mark.parametrize("amap,cb", [(None, None), (np.eye(2), np.array([1.0, 1.0])),
                                     (BI, np.array([0.05, 0.03])), (np.eye(2), np.array([0.04, 0.07]))])
def test_matches_independent_solver(amap, cb):
    R, fa, fp, M = _problem()
    sol = solve_frames(R, fa, fp, M, amap, cb)
    assert sol.converged.all()
    J = objective(sol)
    for i in range(0, R.shape[0], 23):
        ref = _reference(R, fa, fp, M, amap, cb, i)
        x = np.concatenate([sol.activation[i], sol.control[i]])
        assert np.allclose(x, ref.x, atol=1e-8)
        assert J[i] == pytest.approx(2 * ref.cost, rel=1e-9)


def test_kkt_conditions_and_bounds():
    R, fa, fp, M = _problem(seed=3)
    cb = np.array([0.05, 0.03])
    sol = solve_frames(R, fa, fp, M, BI, cb)
    # primal feasibility: the joint moment equation holds to 1e-9 N·m
    F = sol.activation * fa + fp
    Q = 1000.0 * sol.control @ BI
    lhs = np.einsum("ni,nij->nj", F, R) + Q + sol.reserve_nm
    assert np.abs(lhs - M).max() < 1e-8
    # bounds
    assert sol.activation.min() >= 0.01 - 1e-15 and sol.activation.max() <= 1 + 1e-15
    assert np.all(np.abs(sol.control) <= cb + 1e-15)
    # stationarity: gradient 2 w x − Bᵀλ is ≥0 at lower bounds, ≤0 at upper bounds, 0 inside
    lam = sol.multipliers
    g_a = 2 * sol.activation - np.einsum("nij,ni,nj->ni", R, fa, lam)
    inside = (sol.activation > 0.01 + 1e-9) & (sol.activation < 1 - 1e-9)
    assert np.abs(g_a[inside]).max() < 1e-8
    assert g_a[sol.activation <= 0.01 + 1e-12].min() > -1e-8
    # reserves are free: 2 r / r_opt² = λ
    assert np.allclose(2 * sol.reserve_nm, lam, atol=1e-9)


def test_unlimited_actuators_take_the_moment_and_muscles_rest():
    R, fa, fp, M = _problem(seed=5)
    sol = solve_frames(R, fa, fp, M, np.eye(2), np.ones(2))
    # with F_opt = 1000 N·m the actuators are ~cheap: activations stay near their lower bound
    assert np.median(sol.activation) < 0.02
    assert np.abs(sol.reserve_nm).max() < 1.0


def test_tighter_limits_never_lower_cost():
    R, fa, fp, M = _problem(seed=7)
    costs = []
    for lim in (0.07, 0.05, 0.03, 0.0):
        costs.append(objective(solve_frames(R, fa, fp, M, np.eye(2), np.array([lim, lim]))).sum())
    assert all(a <= b + 1e-9 for a, b in zip(costs, costs[1:]))


def test_negative_bound_refused():
    R, fa, fp, M = _problem(n=5)
    with pytest.raises(ValueError, match="limit"):
        solve_frames(R, fa, fp, M, np.eye(2), np.array([-0.1, 0.1]))


@pytest.mark.parametrize("device", [False, True])
def test_six_coordinates_match_independent_solver(device):
    """SYNTHETIC: an OpenSim-sized problem (18 muscles, 6 coordinates: hips, knees, ankles of two
    legs) with per-coordinate reserve optimal forces and per-muscle activation bounds, against
    scipy's BVLS on the reserve-eliminated problem."""
    rng = np.random.default_rng(3)
    n, m, nj = 80, 18, 6
    R = rng.normal(0, 0.04, (n, m, nj))
    fa = rng.uniform(300, 4000, (n, m))
    fp = rng.uniform(0, 30, (n, m))
    M = rng.normal(0, 50, (n, nj))
    amin = np.full(m, 0.01)
    amap = cb = None
    if device:   # a hip-knee device on the right leg only: 2 actuators × 6 coordinates
        amap = np.zeros((2, nj))
        amap[0, 0] = 1.0
        amap[1, 0], amap[1, 1] = 1.0, -1.0
        cb = np.array([0.03, 0.05])
    sol = solve_frames(R, fa, fp, M, amap, cb, reserve_optimal_force_nm=1.0, min_activation=amin)
    assert sol.converged.all()
    assert sol.reserve_nm.shape == (n, nj) and sol.multipliers.shape == (n, nj)
    for i in range(0, n, 9):
        ref = _reference(R, fa, fp, M, amap, cb, i)
        x = np.concatenate([sol.activation[i], sol.control[i]])
        np.testing.assert_allclose(x, ref.x, atol=2e-6)
