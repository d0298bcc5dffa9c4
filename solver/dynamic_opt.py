"""The assisted-CMC problem over one gait cycle with activation dynamics ("dynamic" mode; docs/dynamic.md).

The default solver (:mod:`solver.static_opt`) solves the per-frame problem (docs/solver.md#the-per-frame-problem) independently at every frame,
with excitation = activation. OpenSim CMC additionally couples the frames through first-order
activation dynamics. This module solves the whole cycle at once by direct collocation (CasADi +
Ipopt), as De Groote et al. (2016) did for the muscle redundancy problem:

    minimise   (1/T) ∫₀ᵀ [ Σ_i e_i(t)² + Σ_k u_k(t)² + Σ_j (r_j(t)/r_opt)² ] dt
    subject to Σ_i R_ij (a_i F^act_i + F^pas_i) + (F_opt Aᵀ u)_j + r_j = M_j     (every node, every solved
                                                                                 coordinate j: hip, knee[, ankle, …])
               ȧ_i = f(e_i, a_i)                                                  (activation dynamics)
               a(0) = a(T)                                                        (periodic gait cycle)
               e, a ∈ [a_min, 1],  |u_k| ≤ u_max,k,  r free.

States a (activation), controls e (excitation), u (actuator controls), r (reserves). The cost is
the per-frame problem's with excitation in place of activation, as in CMC (whose cost is on the controls).

Activation dynamics ``activation_model``:

- ``"degroote2016"`` (default): the first-order model of OpenSim's Thelen2003Muscle / CMC,
  ȧ = (e − a)/τ(e, a) with τ = τ_act (0.5 + 1.5a) if e > a else τ_deact / (0.5 + 1.5a)
  (Thelen 2003; Winters 1995), with the switch smoothed by a tanh as in De Groote et al. (2016) and
  OpenSim's DeGrooteFregly2016Muscle:
  ȧ = [ (½ + ½ tanh(b(e−a))) / (τ_act(0.5+1.5a)) + (½ − ½ tanh(b(e−a)))(0.5+1.5a)/τ_deact ] (e − a).
  b = 10 (``smoothing``): OpenSim's DeGrooteFregly2016Muscle documents b = 0.1 as the originally
  published value and recommends 10 "so that the activation and deactivation speeds better match
  the time constants" (opensim-core CHANGELOG, `activation_dynamics_smoothing`). Non-convex: NLP.
- ``"linear"``: ȧ = (e − a)/τ with one time constant τ = (τ_act + τ_deact)/2. The problem is then a
  convex QP (solved by the same Ipopt interior point, which converges to its unique optimum), and
  the dynamic objective is provably ≥ the static one (docs/dynamic.md).

Collocation: backward Euler on a uniform periodic grid of N nodes, t_k = k T/N, k = 0…N−1, node N ≡
node 0: a_k − a_{k−1} = h f(e_k, a_k), h = T/N, with a_{−1} ≡ a_{N−1} (this *is* the periodicity
a(0) = a(T)). The integral of the cost is the rectangle rule over the N nodes (for a periodic
integrand the trapezoidal rule). Backward Euler was chosen over trapezoidal collocation because with
node-wise controls the trapezoidal rule leaves an alternating (e_k, e_{k+1}) direction undetermined
("ringing"), and because with it the linear model's dynamic cost exceeds the static cost exactly:
Σ e_k² = Σ a_k² + (2τ/h) Σ a_k (a_k − a_{k−1}) + (τ/h)² Σ (a_k − a_{k−1})², whose middle sum is
½ Σ (a_k − a_{k−1})² ≥ 0 for a periodic sequence.

Muscle force is F = a F^act + F^pas at each node with the caller's per-node F^act (rigid tendon, as in
the static solver). Inputs with n ≠ N frames (sampled at phase i/n of the cycle) are resampled to the
nodes by periodic linear interpolation; every output array is on the nodes (``DynamicSolution.phase``).

References: Thelen (2003) J Biomech Eng 125:70–77; De Groote, Kinney, Rao, Fregly (2016) "Evaluation
of direct collocation optimal control problem formulations for solving the muscle redundancy
problem", Ann Biomed Eng 44:2922–2936; Winters (1995) Ann Biomed Eng 23:359–374.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from .static_opt import ACTUATOR_OPTIMAL_FORCE_NM, MIN_ACTIVATION, RESERVE_OPTIMAL_FORCE_NM, solve_frames

#: Default collocation nodes per gait cycle (1 % of the cycle; h ≈ 11 ms for a 1.1 s stride, below
#: the 15 ms activation time constant).
DEFAULT_N_NODES = 100
#: Activation time constant τ_act (s): Thelen 2003 / De Groote et al. 2016 (OpenSim default 0.015 s).
ACTIVATION_TIME_CONSTANT_S = 0.015
#: Deactivation time constant τ_deact (s): De Groote et al. 2016 (OpenSim DeGrooteFregly2016 default).
DEACTIVATION_TIME_CONSTANT_S = 0.060
#: tanh smoothing b of the activation/deactivation switch (OpenSim DeGrooteFregly2016Muscle's
#: recommended value; the originally published 0.1 blends the two time constants almost equally).
ACTIVATION_SMOOTHING = 10.0
ACTIVATION_MODELS = ("degroote2016", "linear")
#: A node counts as converged when its moment residual is below this (N·m) …
MOMENT_TOL_NM = 1e-7
#: … and its collocation residual |a_k − a_{k−1} − h f(e_k, a_k)| is below this (activation units).
DYNAMICS_TOL = 1e-7


@dataclass(frozen=True)
class DynamicSolution:
    """Solution over one gait cycle at the N collocation nodes. Shapes (N, m), (N, k), (N, j), (N,)
    (j = the solved coordinates: 2 hip + knee, 3 with the ankle, …).

    The first seven fields mirror :class:`solver.static_opt.QPSolution`.
    """

    activation: np.ndarray          #: a (N, m) state
    control: np.ndarray             #: u (N, k) actuator controls (τ = F_opt u); k = 0 if unassisted
    reserve_nm: np.ndarray          #: r (N, j) N·m
    residual_nm: np.ndarray         #: (N,) max |moment balance| per node (N·m)
    iterations: np.ndarray          #: (N,) Ipopt iterations of the (single) cycle solve, per node
    converged: np.ndarray           #: (N,) bool: solver success and both residuals within tolerance
    multipliers: np.ndarray | None  #: (N, j) moment-balance multipliers in the static convention (2 r/r_opt²)
    excitation: np.ndarray          #: e (N, m) control
    objective: float                #: (1/T) ∫ (Σe² + Σu² + Σ(r/r_opt)²) dt, i.e. mean over nodes
    solver_status: str              #: Ipopt's return status, e.g. 'Solve_Succeeded'
    solve_time_s: float             #: wall time of the solve (s), excluding the one-off problem build
    dynamics_residual: np.ndarray   #: (N, m) |a_k − a_{k−1} − h f(e_k, a_k)| (activation units)
    phase: np.ndarray               #: (N,) node phase in [0, 1): t_k / T
    activation_model: str = "degroote2016"

    @property
    def success(self) -> bool:
        return bool(self.converged.all())


def resample_periodic(y: np.ndarray, n_out: int) -> np.ndarray:
    """Periodic linear interpolation along axis 0 from n samples at phase i/n to n_out at k/n_out."""
    y = np.asarray(y, float)
    n = y.shape[0]
    if n == n_out:
        return y.copy()
    pos = np.arange(n_out) * (n / n_out)
    i0 = np.floor(pos).astype(int)
    w = (pos - i0).reshape((-1,) + (1,) * (y.ndim - 1))
    return (1.0 - w) * y[i0 % n] + w * y[(i0 + 1) % n]


def activation_rate_1_s(excitation, activation, activation_time_constant_s: float,
                        deactivation_time_constant_s: float, model: str = "degroote2016",
                        smoothing: float = ACTIVATION_SMOOTHING):
    """ȧ (1/s) of the first-order activation model; works on numpy arrays and CasADi expressions.

    ``degroote2016``: tanh-smoothed Thelen 2003 switch (De Groote et al. 2016); ``linear``:
    (e − a)/τ with τ = (τ_act + τ_deact)/2.
    """
    e, a = excitation, activation
    if model == "linear":
        return (e - a) / (0.5 * (activation_time_constant_s + deactivation_time_constant_s))
    if model != "degroote2016":
        raise ValueError(f"activation_model {model!r}: expected one of {ACTIVATION_MODELS}")
    import casadi as ca
    tanh = ca.tanh if isinstance(e, (ca.SX, ca.MX, ca.DM)) or isinstance(a, (ca.SX, ca.MX, ca.DM)) else np.tanh
    fac = 0.5 + 1.5 * a
    f = 0.5 * tanh(smoothing * (e - a))
    return ((f + 0.5) / (activation_time_constant_s * fac) + (0.5 - f) * fac / deactivation_time_constant_s) * (e - a)


@functools.lru_cache(maxsize=32)
def _build(n: int, m: int, k: int, model: str, periodic: bool, max_iter: int, j: int = 2):
    """The parametric NLP of one problem size (built once, reused for every trial × configuration):
    n nodes, m muscles, k actuators, j solved coordinates (hip, knee[, ankle, …])."""
    import casadi as ca
    a = ca.SX.sym("a", m, n)
    e = ca.SX.sym("e", m, n)
    u = ca.SX.sym("u", k, n)
    r = ca.SX.sym("r", j, n)
    b = [ca.SX.sym(f"b{q}", m, n) for q in range(j)]   # R_iq F^act_i (m) per node, one per coordinate q
    d = ca.SX.sym("d", j, n)                # M − Rᵀ F^pas (N·m)
    g_act = ca.SX.sym("g_act", j, k)        # F_opt Aᵀ
    h = ca.SX.sym("h")                      # node spacing (s)
    tau_a = ca.SX.sym("tau_a")
    tau_d = ca.SX.sym("tau_d")
    smooth = ca.SX.sym("b")
    w_r = ca.SX.sym("w_r")                  # 1 / r_opt²

    moment = ca.vertcat(*[ca.sum1(bq * a) for bq in b]) + r - d
    if k:
        moment = moment + ca.mtimes(g_act, u)
    rate = activation_rate_1_s(e, a, tau_a, tau_d, model, smooth)
    a_prev = ca.horzcat(a[:, n - 1], a[:, : n - 1])
    dyn = a - a_prev - h * rate
    if not periodic:
        dyn = dyn[:, 1:]
    cost = (ca.sumsqr(e) + ca.sumsqr(u) + w_r * ca.sumsqr(r)) / n
    x = ca.vertcat(ca.vec(a), ca.vec(e), ca.vec(u), ca.vec(r))
    p = ca.vertcat(*[ca.vec(bq) for bq in b], ca.vec(d), ca.vec(g_act), h, tau_a, tau_d, smooth, w_r)
    g = ca.vertcat(ca.vec(moment), ca.vec(dyn))
    opts = {
        "print_time": False,
        "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-10,
                  "max_iter": max_iter, "mu_strategy": "adaptive", "linear_solver": "mumps",
                  "bound_relax_factor": 0.0},   # bounds hold exactly (no Ipopt relaxation)
    }
    solver = ca.nlpsol("dynamic_cmc", "ipopt", {"x": x, "p": p, "f": cost, "g": g}, opts)
    return solver, int(g.shape[0])


def solve_cycle(
    moment_arm_m: np.ndarray,
    active_force_n: np.ndarray,
    passive_force_n: np.ndarray,
    joint_moment_nm: np.ndarray,
    actuator_map: np.ndarray | None = None,
    control_bound: np.ndarray | None = None,
    *,
    cycle_duration_s: float,
    actuator_optimal_force_nm: float = ACTUATOR_OPTIMAL_FORCE_NM,
    reserve_optimal_force_nm: float = RESERVE_OPTIMAL_FORCE_NM,
    min_activation: float = MIN_ACTIVATION,
    activation_time_constant_s: float = ACTIVATION_TIME_CONSTANT_S,
    deactivation_time_constant_s: float = DEACTIVATION_TIME_CONSTANT_S,
    n_nodes: int | None = None,
    periodic: bool = True,
    activation_model: str = "degroote2016",
    smoothing: float = ACTIVATION_SMOOTHING,
    warm_start: DynamicSolution | None = None,
    max_iter: int = 500,
) -> DynamicSolution:
    """Solve the assisted-CMC problem over one gait cycle with activation dynamics.

    Parameters
    ----------
    moment_arm_m : (n, m, j) moment arms (m) about the j solved coordinates (hip_flexion, knee_angle
        and, for the ankle variant, ankle_angle: the model variant's ``dofs``), OpenSim sign.
    active_force_n : (n, m) muscle force per unit activation (N).
    passive_force_n : (n, m) passive muscle force (N).
    joint_moment_nm : (n, j) measured net joint moments (N·m), the same coordinates.
        The n frames are at phase i/n of one gait cycle; they are resampled to ``n_nodes`` nodes
        (default 100) by periodic linear interpolation if n differs.
    actuator_map : (k, j) ∂φ/∂q of the device (rows actuators, columns the solved coordinates; a
        hip–knee device has zero columns at the other coordinates), or None (unassisted).
    control_bound : (k,) upper bound of |u| per actuator (1 = ideal, T/F_opt if limited); default 1.
    cycle_duration_s : stride time T (s).
    activation_time_constant_s, deactivation_time_constant_s : τ_act, τ_deact (s).
    periodic : impose a(0) = a(T) (otherwise a(0) is free).
    activation_model : 'degroote2016' (smoothed Thelen 2003, default) or 'linear'.
    smoothing : tanh smoothing b of the degroote2016 switch.
    warm_start : initial guess (a previous solution on the same nodes); default: the static
        solution at the nodes with e = a.
    max_iter : Ipopt iteration limit (a solve that hits it is reported, not dropped).

    Returns a :class:`DynamicSolution` on the nodes. A failed or inaccurate solve is reported in
    ``solver_status`` and ``converged`` (never dropped); the arrays then hold Ipopt's last iterate.
    """
    R = np.asarray(moment_arm_m, float)
    fa = np.asarray(active_force_n, float)
    fp = np.asarray(passive_force_n, float)
    M = np.asarray(joint_moment_nm, float)
    if R.ndim != 3 or R.shape[2] < 1:
        raise ValueError(f"moment_arm_m: expected shape (n, m, j), got {R.shape}")
    n_in, m, nj = R.shape
    if fa.shape != (n_in, m) or fp.shape != (n_in, m) or M.shape != (n_in, nj):
        raise ValueError(f"active_force_n {fa.shape}, passive_force_n {fp.shape}, joint_moment_nm {M.shape}: "
                         f"expected ({n_in}, {m}), ({n_in}, {m}), ({n_in}, {nj})")
    for name, arr in (("moment_arm_m", R), ("active_force_n", fa), ("passive_force_n", fp), ("joint_moment_nm", M)):
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0]
            raise ValueError(f"{name}: non-finite value at index {tuple(int(i) for i in bad)}")
    if not (np.isfinite(cycle_duration_s) and cycle_duration_s > 0):
        raise ValueError(f"cycle_duration_s must be > 0 s, got {cycle_duration_s!r}")
    for name, v in (("activation_time_constant_s", activation_time_constant_s),
                    ("deactivation_time_constant_s", deactivation_time_constant_s),
                    ("reserve_optimal_force_nm", reserve_optimal_force_nm),
                    ("actuator_optimal_force_nm", actuator_optimal_force_nm)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")
    if not (0 <= min_activation < 1):
        raise ValueError(f"min_activation must be in [0, 1), got {min_activation!r}")
    if activation_model not in ACTIVATION_MODELS:
        raise ValueError(f"activation_model {activation_model!r}: expected one of {ACTIVATION_MODELS}")
    n = int(n_nodes) if n_nodes is not None else DEFAULT_N_NODES
    if n < 3:
        raise ValueError(f"n_nodes must be ≥ 3, got {n}")
    if n != n_in:
        R, fa, fp, M = (resample_periodic(x, n) for x in (R, fa, fp, M))

    if actuator_map is None:
        k = 0
        A = np.zeros((0, nj))
        ub = np.zeros(0)
    else:
        A = np.asarray(actuator_map, float)
        if A.ndim != 2 or A.shape[1] != nj or A.shape[0] < 1:
            raise ValueError(f"actuator_map: expected shape (k, {nj}) (actuators × solved coordinates), got {A.shape}")
        k = A.shape[0]
        ub = np.asarray(control_bound if control_bound is not None else np.ones(k), float)
        if ub.shape != (k,) or np.any(~np.isfinite(ub)) or np.any(ub < 0):
            raise ValueError(f"control_bound: expected {k} finite bounds ≥ 0, got {ub!r}")

    # Static solution at the nodes: the initial guess (and e = a).
    static = solve_frames(R, fa, fp, M, A if k else None, ub if k else None,
                          actuator_optimal_force_nm=actuator_optimal_force_nm,
                          reserve_optimal_force_nm=reserve_optimal_force_nm, min_activation=min_activation)

    solver, n_g = _build(n, m, k, activation_model, bool(periodic), int(max_iter), nj)
    h = cycle_duration_s / n
    b = [(R[:, :, q] * fa).T.ravel("F") for q in range(nj)]  # R_iq F^act_i, (m, n) per coordinate
    d = (M - np.einsum("nij,ni->nj", R, fp)).T               # (j, n)
    g_act = actuator_optimal_force_nm * A.T                  # (j, k)
    p = np.concatenate([*b, d.ravel("F"), g_act.ravel("F"),
                        [h, activation_time_constant_s, deactivation_time_constant_s, smoothing,
                         1.0 / reserve_optimal_force_nm ** 2]])
    nm_, nk = m * n, k * n
    # u is vec'd column-major from (k, n): index = node·k + actuator, hence np.tile.
    lbx = np.concatenate([np.full(2 * nm_, min_activation), np.tile(-ub, n), np.full(nj * n, -np.inf)])
    ubx = np.concatenate([np.ones(2 * nm_), np.tile(ub, n), np.full(nj * n, np.inf)])
    if warm_start is None:
        x0 = np.concatenate([static.activation.T.ravel("F"), static.activation.T.ravel("F"),
                             static.control.T.ravel("F"), static.reserve_nm.T.ravel("F")])
    else:
        if warm_start.activation.shape != (n, m) or warm_start.control.shape != (n, k):
            raise ValueError(f"warm_start: solution of shape {warm_start.activation.shape} / "
                             f"{warm_start.control.shape}, expected ({n}, {m}) / ({n}, {k})")
        x0 = np.concatenate([warm_start.activation.T.ravel("F"), warm_start.excitation.T.ravel("F"),
                             warm_start.control.T.ravel("F"), warm_start.reserve_nm.T.ravel("F")])
    t0 = time.perf_counter()
    out = solver(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=np.zeros(n_g), ubg=np.zeros(n_g))
    elapsed = time.perf_counter() - t0
    stats = solver.stats()
    x = np.asarray(out["x"]).ravel()
    lam_g = np.asarray(out["lam_g"]).ravel()
    act = x[:nm_].reshape((m, n), order="F").T
    exc = x[nm_:2 * nm_].reshape((m, n), order="F").T
    ctl = x[2 * nm_:2 * nm_ + nk].reshape((k, n), order="F").T
    res = x[2 * nm_ + nk:].reshape((nj, n), order="F").T
    # Residuals recomputed in numpy (independently of CasADi's constraint evaluation).
    q_act = ctl @ g_act.T if k else np.zeros((n, nj))
    mom = np.einsum("ni,nij->nj", act * fa + fp, R) + q_act + res - M
    residual = np.abs(mom).max(axis=1)
    rate = activation_rate_1_s(exc, act, activation_time_constant_s, deactivation_time_constant_s,
                               activation_model, smoothing)
    dyn = np.abs(act - np.roll(act, 1, axis=0) - h * rate)
    if not periodic:
        dyn[0] = 0.0
    status = str(stats.get("return_status", "unknown"))
    ok = bool(stats.get("success", False))
    converged = ok & (residual <= MOMENT_TOL_NM) & (dyn.max(axis=1) <= DYNAMICS_TOL)
    objective = float(((exc ** 2).sum() + (ctl ** 2).sum() + ((res / reserve_optimal_force_nm) ** 2).sum()) / n)
    return DynamicSolution(
        activation=act, control=ctl, reserve_nm=res, residual_nm=residual,
        iterations=np.full(n, int(stats.get("iter_count", -1))), converged=converged,
        multipliers=-n * lam_g[:nj * n].reshape((nj, n), order="F").T,
        excitation=exc, objective=objective, solver_status=status, solve_time_s=elapsed,
        dynamics_residual=dyn, phase=np.arange(n) / n, activation_model=activation_model,
    )
