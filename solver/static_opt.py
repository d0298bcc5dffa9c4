"""The per-frame assisted-CMC problem (docs/solver.md#the-per-frame-problem), solved exactly and vectorised over frames.

At every frame, with muscle activations a (bounds a_min…1), actuator controls u (bounds ±u_max)
and reserve torques r (free), minimise

    J = Σ_i a_i² + Σ_k u_k² + Σ_j (r_j / r_opt)²

subject to, for each joint j,  Σ_i R_ij (a_i F^act_i + F^pas_i) + Σ_k A_kj F_opt u_k + r_j = M_j,

i.e. a strictly convex QP with a diagonal Hessian, one equality constraint per coordinate (two for
the hip–knee model, six for an OpenSim model's hips, knees and ankles) and box bounds:

    min Σ w_n x_n²   s.t.  B x = d,  lo ≤ x ≤ hi.

Method (dual Newton): for multipliers λ ∈ R^k the Lagrangian is minimised in closed form,
x_n(λ) = clip((Bᵀλ)_n / (2 w_n), lo_n, hi_n); the dual g(λ) = Σ w x(λ)² − λᵀ(B x(λ) − d) is
concave, piecewise quadratic and — because the reserves are free with positive weight — strictly
concave, with gradient d − B x(λ) and generalized Hessian −B D Bᵀ, D = diag(1/(2w)) over the
variables not at a bound. A damped (Armijo) Newton iteration on λ converges in a handful of
iterations to machine precision; at convergence x(λ) satisfies every KKT condition by construction
(stationarity with the bound multipliers, complementarity, bounds) except primal feasibility, so the
equality residual |B x − d| (N·m) *is* the KKT residual that is reported and tested.

All frames (and any stacked batch, e.g. frames × configurations) are solved simultaneously with
numpy; each 2×2 Newton system is solved in closed form, larger ones (k > 2) by batched
``numpy.linalg.solve``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Default lower activation bound (docs/solver.md#the-per-frame-problem; OpenSim CMC default minimum control 0.01).
MIN_ACTIVATION = 0.01
#: Default reserve optimal force r_opt (N·m). Small, so reserves are a last resort (docs/solver.md#the-per-frame-problem).
RESERVE_OPTIMAL_FORCE_NM = 1.0
#: Default exoskeleton actuator optimal force F_opt (N·m): the reference study's value (docs/solver.md#the-per-frame-problem).
ACTUATOR_OPTIMAL_FORCE_NM = 1000.0


@dataclass(frozen=True)
class QPSolution:
    """Solution of a batch of frame QPs. Shapes: (n, m), (n, k), (n, j), (n,) (j coordinates)."""

    activation: np.ndarray
    control: np.ndarray
    reserve_nm: np.ndarray
    residual_nm: np.ndarray     #: max |B x − d| per frame (N·m): the KKT residual
    iterations: np.ndarray      #: Newton iterations per frame
    converged: np.ndarray       #: bool per frame
    multipliers: np.ndarray     #: λ (n, j), cost per N·m
    fallback: np.ndarray | None = None  #: bool per frame: solved by the BVLS fallback


def solve_frames(
    moment_arm_m: np.ndarray,
    active_force_n: np.ndarray,
    passive_force_n: np.ndarray,
    joint_moment_nm: np.ndarray,
    actuator_map: np.ndarray | None = None,
    control_bound: np.ndarray | None = None,
    *,
    actuator_optimal_force_nm: float = ACTUATOR_OPTIMAL_FORCE_NM,
    reserve_optimal_force_nm: float = RESERVE_OPTIMAL_FORCE_NM,
    min_activation: float = MIN_ACTIVATION,
    tol_nm: float = 1e-9,
    max_iter: int = 60,
) -> QPSolution:
    """Solve the assisted static-optimisation QP at every frame.

    Parameters
    ----------
    moment_arm_m : (n, m, j) moment arms (m) about the j coordinates (hip_flexion, knee_angle for
        the MyoLeg model; any number for an OpenSim model), OpenSim sign.
    active_force_n : (n, m) muscle force per unit activation (N).
    passive_force_n : (n, m) passive muscle force (N).
    joint_moment_nm : (n, j) measured net joint moments (N·m).
    actuator_map : (k, j) or (n, k, j) ∂φ/∂q of the device (rows actuators), or None
        (unassisted; equivalently a zero control bound).
    control_bound : (k,) or (n, k) upper bound of |u| per actuator (1 = ideal, T/F_opt if limited).
    reserve_optimal_force_nm : r_opt (N·m), scalar or (j,) per coordinate.
    min_activation : lower activation bound, scalar or (m,) per muscle (OpenSim: min_control).
    """
    R = np.asarray(moment_arm_m, float)
    fa = np.asarray(active_force_n, float)
    fp = np.asarray(passive_force_n, float)
    M = np.asarray(joint_moment_nm, float)
    n, m, nj = R.shape
    # Constraint matrix per frame B (n, j, nv): muscles, actuators, reserves.
    b_mus = np.einsum("nij,ni->nji", R, fa)                       # (n, 2, m)
    d = M - np.einsum("nij,ni->nj", R, fp)                         # (n, 2)
    blocks = [b_mus]
    w = [np.ones(m)]
    lo = [np.broadcast_to(np.asarray(min_activation, float), (n, m))]
    hi = [np.ones((n, m))]
    k = 0
    if actuator_map is not None:
        A = np.asarray(actuator_map, float)
        if A.ndim == 2:
            A = np.broadcast_to(A, (n,) + A.shape)
        k = A.shape[1]
        blocks.append(actuator_optimal_force_nm * np.swapaxes(A, 1, 2))
        ub = np.broadcast_to(np.asarray(control_bound if control_bound is not None else np.ones(k), float), (n, k))
        if np.any(ub < 0):
            raise ValueError("control_bound: torque limits must be ≥ 0 N·m")
        w.append(np.ones(k))
        lo.append(-ub)
        hi.append(ub)
    blocks.append(np.broadcast_to(np.eye(nj)[None], (n, nj, nj)))
    w.append(np.broadcast_to(1.0 / np.asarray(reserve_optimal_force_nm, float) ** 2, (nj,)))
    lo.append(np.full((n, nj), -np.inf))
    hi.append(np.full((n, nj), np.inf))
    B = np.concatenate(blocks, axis=2)
    w = np.concatenate(w)
    lo = np.concatenate(lo, axis=1)
    hi = np.concatenate(hi, axis=1)
    inv2w = 0.5 / w

    def primal(lam):
        z = np.einsum("njv,nj->nv", B, lam) * inv2w
        return np.clip(z, lo, hi), z

    def dual(lam, x):
        return np.einsum("nv,v->n", x * x, w) - np.einsum("nj,nj->n", lam, np.einsum("njv,nv->nj", B, x) - d)

    lam = np.zeros((n, nj))
    x, z = primal(lam)
    g = dual(lam, x)
    iters = np.zeros(n, dtype=int)
    active = np.ones(n, dtype=bool)
    for _ in range(max_iter):
        grad = d - np.einsum("njv,nv->nj", B, x)                   # ∇g (n, 2)
        res = np.abs(grad).max(axis=1)
        active &= res > tol_nm
        if not active.any():
            break
        idx = np.nonzero(active)[0]
        Bi = B[idx]
        free = ((z[idx] > lo[idx]) & (z[idx] < hi[idx])).astype(float) * inv2w
        H = np.einsum("njv,nv,nkv->njk", Bi, free, Bi)             # B D Bᵀ (n, j, j), SPD
        gi = grad[idx]
        if nj == 2:
            det = H[:, 0, 0] * H[:, 1, 1] - H[:, 0, 1] * H[:, 1, 0]
            step = np.stack([H[:, 1, 1] * gi[:, 0] - H[:, 0, 1] * gi[:, 1],
                             -H[:, 1, 0] * gi[:, 0] + H[:, 0, 0] * gi[:, 1]], axis=1) / det[:, None]
        else:
            step = np.linalg.solve(H, gi[:, :, None])[:, :, 0]
        slope = np.einsum("nj,nj->n", gi, step)                    # > 0 (ascent direction)
        t = np.ones(idx.size)
        pending = np.ones(idx.size, dtype=bool)
        lam_new = lam[idx].copy()
        for _ls in range(40):
            cand = lam[idx[pending]] + t[pending, None] * step[pending]
            zc = np.einsum("njv,nj->nv", Bi[pending], cand) * inv2w
            xc = np.clip(zc, lo[idx[pending]], hi[idx[pending]])
            gc = (np.einsum("nv,v->n", xc * xc, w)
                  - np.einsum("nj,nj->n", cand, np.einsum("njv,nv->nj", Bi[pending], xc) - d[idx[pending]]))
            ok = gc >= g[idx[pending]] + 1e-4 * t[pending] * slope[pending] - 1e-12 * np.abs(g[idx[pending]])
            sel = np.nonzero(pending)[0]
            lam_new[sel[ok]] = cand[ok]
            pending[sel[ok]] = False
            t[sel[~ok]] *= 0.5
            if not pending.any():
                break
        lam_new[pending] = lam[idx[pending]] + t[pending, None] * step[pending]
        lam[idx] = lam_new
        zi = np.einsum("njv,nj->nv", Bi, lam_new) * inv2w
        z[idx] = zi
        x[idx] = np.clip(zi, lo[idx], hi[idx])
        g[idx] = dual(lam_new, x[idx]) if idx.size == n else (
            np.einsum("nv,v->n", x[idx] ** 2, w)
            - np.einsum("nj,nj->n", lam_new, np.einsum("njv,nv->nj", Bi, x[idx]) - d[idx]))
        iters[idx] += 1
    residual = np.abs(d - np.einsum("njv,nv->nj", B, x)).max(axis=1)
    fallback = residual > max(tol_nm, 1e-7)
    for i in np.nonzero(fallback)[0]:
        x[i], lam[i] = _solve_frame_bvls(B[i], d[i], w, lo[i], hi[i], nj)
    if fallback.any():
        residual = np.abs(d - np.einsum("njv,nv->nj", B, x)).max(axis=1)
    converged = residual <= max(tol_nm, 1e-7)
    return QPSolution(
        activation=x[:, :m],
        control=x[:, m:m + k],
        reserve_nm=x[:, m + k:],
        residual_nm=residual,
        iterations=iters,
        converged=converged,
        multipliers=lam,
        fallback=fallback,
    )


def _solve_frame_bvls(B: np.ndarray, d: np.ndarray, w: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                      n_reserves: int = 2):
    """Exact fallback for one frame: eliminate the free reserves (the last ``n_reserves`` variables),
    r = d − B' x', and solve min Σ w x'² + Σ w_r (d − B'x')² with bounds by scipy's bounded-variable
    least squares (Stark & Parker 1995). Used where the dual Newton iteration stalls, which happens
    (rarely: 1 frame in 18.6 M on the 2 N·m grid) when a tightly bounded, very cheap actuator
    switches between its bounds within a tiny band of multipliers."""
    from scipy.optimize import lsq_linear

    nv = B.shape[1] - n_reserves
    sw = np.sqrt(w[:nv])
    swr = np.sqrt(w[nv:])
    C = np.vstack([np.diag(sw), swr[:, None] * B[:, :nv]])
    e = np.concatenate([np.zeros(nv), swr * d])
    sol = lsq_linear(C, e, bounds=(lo[:nv], hi[:nv]), method="bvls", tol=1e-15, max_iter=10 * nv)
    xv = np.clip(sol.x, lo[:nv], hi[:nv])
    r = d - B[:, :nv] @ xv
    lam = 2.0 * w[nv:] * r
    return np.concatenate([xv, r]), lam


def objective(sol: QPSolution, reserve_optimal_force_nm=RESERVE_OPTIMAL_FORCE_NM) -> np.ndarray:
    """Cost J per frame (dimensionless)."""
    return ((sol.activation ** 2).sum(1) + (sol.control ** 2).sum(1)
            + ((sol.reserve_nm / reserve_optimal_force_nm) ** 2).sum(1))
