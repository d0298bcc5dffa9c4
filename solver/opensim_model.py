"""Musculoskeletal geometry of a user's OpenSim model (``.osim``), read through the OpenSim API.

The provider mirrors :class:`exopareto.solver.model.MuscleModel` (MyoLeg): for frames of
coordinate values it returns a :class:`~exopareto.solver.model.MuscleGeometry` — musculotendon
length (m), lengthening velocity (m/s), moment arms (m) about every *actuated* coordinate, and the
rigid-tendon force capacity per unit activation and passive force (N) — plus the per-muscle
parameters (max isometric force, optimal fibre length, tendon slack length, pennation at optimal
fibre length). The solver (:mod:`exopareto.solver.static_opt`), the metabolic model
(:mod:`exopareto.solver.metabolics`) and the store consume it unchanged.

OpenSim is an optional extra (``pip install "exopareto[opensim]"``, PyPI package ``opensim``):
importing this module does not import it; building a model without it raises
:class:`OpenSimMissingError` naming the extra.

Conventions and methods (docs/model.md, "OpenSim models"):

- Coordinates in the model's own units (rad for rotational, m for translational), in the model's
  coordinate order; sign = OpenSim's (``hip_flexion``, ``knee_angle``, ``ankle_angle`` of
  gait2392/gait10dof: flexion / dorsiflexion positive, the knee *extension* positive in
  gait10dof — whatever the model defines).
- Musculotendon length ``L`` = ``Muscle.getLength`` after ``realizePosition``. Moment arm
  ``r = −∂L/∂q`` by central differences of ``L`` (step :data:`FD_STEP`), which is what OpenSim's
  ``computeMomentArm`` returns for a path whose length depends on q alone (checked in
  tests/solver/test_opensim.py to < 1e-7 m); one ``realizePosition`` per perturbation serves
  every muscle (13 realisations per frame for 6 coordinates, instead of one ``computeMomentArm``
  call per muscle × coordinate), and only the muscles crossing the perturbed coordinate are
  re-evaluated; the others' moment arm about it is exactly 0.
- Coupled coordinates (``CoordinateCouplerConstraint``, e.g. Rajagopal 2016's patella
  ``knee_angle_r_beta`` = f(``knee_angle_r``)): the dependent coordinate is set from its coupling
  function at every pose, so a pose needs no constraint assembly and ∂L/∂q about the independent
  coordinate is the total derivative through the coupling (what ``computeMomentArm`` returns on the
  constrained model). Dependent coordinates are never balanced on their own. Models with other
  enforced constraints fall back to ``Model.assemble``, whose residual (≈ 1e-8 m, "Unable to
  achieve required assembly error tolerance") would make finite differences noisy: that is why
  coupler constraints are evaluated directly.
- Locked coordinates stay at their default value and are never balanced (Rajagopal 2016: subtalar,
  MTP, wrists).
- Actuated (balanced) coordinates: by default the unlocked, independent coordinates about which
  some muscle has a moment arm larger than :data:`CROSSING_THRESHOLD_M` *and* larger than
  :data:`CROSSING_RELATIVE` × that muscle's largest moment arm at one of a few probe poses (for
  gait10dof: hip, knee and ankle of both legs; Rajagopal 2016: hip flexion, adduction and rotation,
  knee and ankle of both legs; translations and the arms carry no muscle and are left to the
  residuals). ``actuated=`` chooses them (a base name such as ``hip_flexion`` means both legs'
  ``hip_flexion_r`` and ``hip_flexion_l``); a muscle's lengthening velocity always uses every
  moving coordinate it crosses, balanced or not.
- Strength: ``strength_scale`` multiplies every muscle's max isometric force (the subject scaling
  rules are in :mod:`exopareto.solver.opensim_simulate`, :func:`strength_scale_factor`).
- Force capacity (rigid tendon, OpenSim ``Millard2012EquilibriumMuscle`` with
  ``ignore_tendon_compliance``; what OpenSim's StaticOptimization uses through
  ``calcInextensibleTendonActiveFiberForce(s, 1)``): fibre length from the fixed-width pennation
  model ``l_m = sqrt((L − l_Ts)² + (l_opt sin α₀)²)`` (clamped at the muscle's minimum fibre
  length), ``cos α = (L − l_Ts)/l_m``, fibre velocity ``v_m = v_MT cos α``; active capacity
  ``F0 · f_L(l_m/l_opt) · f_V(v_m/(l_opt v_max)) · cos α`` with the muscle's own Millard curves
  evaluated by the API (``calcValue``); the projection cos α follows OpenSim SO by default (see
  :data:`PENNATION_MODES`). Passive fibre force ``F0 · f_PE(l̃) · cos α`` only with
  ``passive=True``: OpenSim's StaticOptimization overrides each muscle's force with a·F_opt and so
  applies no passive force (its forces + reserves reproduce the inverse-dynamics moments to
  < 0.001 N·m on the shared example; adding passive forces would leave 2–3 N·m RMS).

References: Millard, M., Uchida, T., Seth, A., Delp, S. L. (2013). Flexing computational muscle:
modeling and simulation of musculotendon dynamics. J Biomech Eng 135(2):021005. Delp, S. L. et al.
(2007). OpenSim: open-source software to create and analyze dynamic simulations of movement. IEEE
TBME 54(11):1940–1950.
"""

from __future__ import annotations

import functools
import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from exopareto.datasets.errors import DataError

from .muscle import MuscleGeometry

#: Central-difference step for ∂L/∂q (rad or m). Truncation error O(h²·L''') < 1e-12 m and
#: round-off ≈ 1e-16·L/h < 1e-10 m for musculotendon lengths below 1 m.
FD_STEP = 1e-6
#: A muscle "crosses" a coordinate when |∂L/∂q| exceeds this (m/rad) at any probe pose …
CROSSING_THRESHOLD_M = 1e-4
#: … and exceeds this fraction of the muscle's largest |∂L/∂q| over all coordinates and probe poses
#: (robust to numerical residue of a constraint assembly, which is relative to nothing physical).
CROSSING_RELATIVE = 1e-3
#: Offsets (rad) of the probe poses from the default pose used to find crossings.
PROBE_OFFSETS_RAD = (-0.4, 0.0, 0.4)

#: Slow-twitch fibre ratios of the Gait10dof18musc / gait2354 muscles: the
#: ``ratio_slow_twitch_fibers`` of the Umberger2010 probe in opensim-models
#: ``Pipelines/Gait10dof18musc/OutputReference/subject01_metabolics.osim`` (the example's own
#: metabolics model). Used when the model has no Umberger probe of its own; else 0.5 (the probe's
#: default) for unknown names.
GAIT10DOF_SLOW_TWITCH_RATIO: dict[str, float] = {
    "hamstrings": 0.49, "bifemsh": 0.53, "glut_max": 0.55, "iliopsoas": 0.50, "rect_fem": 0.39,
    "vasti": 0.50, "gastroc": 0.54, "soleus": 0.80, "tib_ant": 0.70,
}
#: OpenSim Umberger2010 probe default slow-twitch ratio (``ratio_slow_twitch_fibers``).
DEFAULT_SLOW_TWITCH_RATIO = 0.5


#: How the active force capacity is projected onto the tendon:
#: - ``"opensim_so"``: exactly as OpenSim 4.x's StaticOptimization (through
#:   ``Millard2012EquilibriumMuscle::calcActiveFiberForceAlongTendon``), which evaluates the
#:   pennation angle with the *normalised* fibre length l̃ as if it were a length in metres,
#:   sin α = l_opt sin α₀ / l̃ — so cos α ≈ 1 (≥ 0.9994 for gait10dof). Reproducing it is what
#:   makes activations comparable with OpenSim SO's.
#: - ``"physical"``: the fixed-width pennation model's real angle, sin α = l_opt sin α₀ / l_m
#:   (what the muscle's forward dynamics uses); up to 9 % less force for the soleus.
PENNATION_MODES = ("opensim_so", "physical")


#: How moment arms r and lengthening speeds v are computed:
#: - ``"opensim"`` (default): r = ``Muscle.computeMomentArm`` (OpenSim's MomentArmSolver: the
#:   generalized force of a unit path tension, i.e. what the model's dynamics — and so OpenSim's
#:   StaticOptimization and CMC — apply) and v = ``getLengtheningSpeed``;
#: - ``"length"``: r = −∂L/∂q by central differences of the path length, v = Σ ∂L/∂q q̇.
#: The two agree to < 1e-7 m on Gait10dof18musc, but not where a wrapping path's length is not
#: consistent with its forces: on Rajagopal 2016 the gastrocnemius over the femoral condyles near
#: knee extension has −∂L/∂q_knee ≈ 1.3 mm but a path moment arm of 17.5 mm (its velocity differs
#: accordingly), and OpenSim SO's forces balance the inverse dynamics only with the latter.
MOMENT_ARM_METHODS = ("opensim", "length")


#: Low-pass cut-off (Hz) of the coordinates, as the Gait10dof18musc example's AnalyzeTool/ID set-ups.
COORDINATE_CUTOFF_HZ = 6.0


class OpenSimMissingError(ImportError):
    """The optional dependency ``opensim`` is not installed."""


def opensim_module():
    """Import the OpenSim Python bindings (lazily), with a clear error naming the extra."""
    try:
        import opensim
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise OpenSimMissingError(
            "OpenSim models need the optional extra: pip install 'exopareto[opensim]' "
            f"(PyPI package opensim==4.6; import failed: {exc})") from exc
    opensim.Logger.setLevelString("error")
    # OpenSim logs to ./opensim.log by default; write nothing into the user's working directory.
    opensim.Logger.removeFileSink()
    return opensim


def available() -> bool:
    """True if the OpenSim bindings can be imported."""
    try:
        opensim_module()
    except OpenSimMissingError:
        return False
    return True


@dataclass(frozen=True)
class OpenSimGeometry(MuscleGeometry):
    """:class:`MuscleGeometry` plus the rigid-tendon fibre state (arrays (n, m)).

    ``moment_arm_m`` is (n, m, k) over :attr:`OpenSimModel.dofs`; ``norm_fiber_length`` is
    l_m/l_opt and ``norm_fiber_velocity`` v_m/l_opt (l_opt/s, lengthening positive).
    """

    fiber_length_m: np.ndarray = None
    fiber_velocity_m_s: np.ndarray = None
    cos_pennation: np.ndarray = None
    #: f_L(l̃): the probe's ``F_iso`` (OpenSim ``getActiveForceLengthMultiplier``).
    active_force_length_multiplier: np.ndarray = None
    #: f_V(ṽ) (dimensionless).
    force_velocity_multiplier: np.ndarray = None


class OpenSimModel:
    """Muscle geometry of an OpenSim model, one ``Model``/``State`` per instance (not thread-safe).

    Build through :func:`get_opensim_model` (cached per file path and modification time).
    """

    def __init__(self, path: str | os.PathLike, actuated: tuple[str, ...] | None = None,
                 pennation: str = "opensim_so", passive: bool = False, strength_scale: float = 1.0,
                 moment_arms: str = "opensim", damping: bool = False):
        if pennation not in PENNATION_MODES:
            raise ValueError(f"pennation {pennation!r}: expected one of {', '.join(PENNATION_MODES)}")
        if moment_arms not in MOMENT_ARM_METHODS:
            raise ValueError(f"moment_arms {moment_arms!r}: expected one of {', '.join(MOMENT_ARM_METHODS)}")
        #: How moment arms and lengthening speeds are computed (:data:`MOMENT_ARM_METHODS`).
        self.moment_arms = moment_arms
        osim = opensim_module()
        self.pennation = pennation
        #: Whether the passive fibre force enters the moment balance (OpenSim SO: no).
        self.passive = bool(passive)
        #: Whether the Millard fibre damping force F0·β·ṽ·cos α (β = the muscle's fiber_damping,
        #: ṽ = v_m/(l_opt·v_max), lengthening positive; Millard et al. 2013 eq. for the damped
        #: equilibrium model) enters the balance as an activation-independent force (OpenSim SO: no).
        self.damping = bool(damping)
        if not (isinstance(strength_scale, (int, float, np.floating)) and np.isfinite(strength_scale)
                and 0.1 <= strength_scale <= 10.0):
            raise DataError(f"strength scale {strength_scale!r}: expected a factor in [0.1, 10]",
                            field="strength_scale")
        #: Factor applied to every muscle's max isometric force (1 = the model's own values).
        self.strength_scale = float(strength_scale)
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p}: OpenSim model file not found")
        self.path = str(p)
        self.opensim_version = getattr(osim, "__version__", "unknown")
        try:
            self._model = osim.Model(self.path)
            self._state = self._model.initSystem()
        except Exception as exc:  # OpenSim raises RuntimeError subclasses with its own message
            raise DataError(f"OpenSim could not load the model: {exc}", file=self.path) from None
        m = self._model
        self.name = m.getName()
        cs = m.getCoordinateSet()
        self._coords = [cs.get(i) for i in range(cs.getSize())]
        self.coordinate_names = tuple(c.getName() for c in self._coords)
        self.coordinate_locked = np.array([bool(c.getDefaultLocked()) for c in self._coords])
        self.coordinate_default = np.array([c.getDefaultValue() for c in self._coords])
        self.coordinate_rotational = np.array([c.getMotionType() == 1 for c in self._coords])
        # Coupler constraints evaluated directly (dependent = f(independent)); any other enforced
        # constraint falls back to assembly.
        self._couplers: list[tuple[int, list[int], object]] = []
        other = []
        cset = m.getConstraintSet()
        for i in range(cset.getSize()):
            con = cset.get(i)
            if not con.isEnforced(self._state):
                continue
            cc = osim.CoordinateCouplerConstraint.safeDownCast(con)
            if cc is None:
                other.append(con.getName())
                continue
            names = cc.getIndependentCoordinateNames()
            ind = [self.coordinate_names.index(names.get(j)) for j in range(names.getSize())]
            dep = self.coordinate_names.index(cc.getDependentCoordinateName())
            self._couplers.append((dep, ind, cc.getFunction()))
        self._assemble = bool(other)
        #: Coordinates set by a coupler constraint (never balanced on their own).
        self.coordinate_dependent = np.zeros(len(self._coords), dtype=bool)
        for dep, _, _ in self._couplers:
            self.coordinate_dependent[dep] = True
        #: Coupled coordinates: {dependent: independent} (single-independent couplers).
        self.couplings = {self.coordinate_names[dep]: self.coordinate_names[ind[0]]
                          for dep, ind, _ in self._couplers if len(ind) == 1}

        mset = m.getMuscles()
        muscles, others = [], []
        for i in range(mset.getSize()):
            mu = mset.get(i)
            if not mu.get_appliesForce():
                continue
            mill = osim.Millard2012EquilibriumMuscle.safeDownCast(mu)
            (muscles if mill is not None else others).append(mill if mill is not None else mu)
        if others:
            kinds = sorted({o.getConcreteClassName() for o in others})
            raise DataError(f"muscles of type {', '.join(kinds)} ({others[0].getName()}, …) are not "
                            "supported; only Millard2012EquilibriumMuscle", file=self.path,
                            field=others[0].getName())
        if not muscles:
            raise DataError("the model has no (force-applying) Millard2012EquilibriumMuscle",
                            file=self.path)
        self._muscles = muscles
        self.muscles = tuple(mu.getName() for mu in muscles)
        #: The model's own max isometric forces (N) and the ones used (× strength_scale).
        self.model_max_isometric_force_n = np.array([mu.getMaxIsometricForce() for mu in muscles])
        self.max_isometric_force_n = self.model_max_isometric_force_n * self.strength_scale
        self.optimal_fiber_length_m = np.array([mu.getOptimalFiberLength() for mu in muscles])
        self.tendon_slack_length_m = np.array([mu.getTendonSlackLength() for mu in muscles])
        from .osim_checks import check_opensim_model   # issue 23: implausible models refused

        check_opensim_model(self.path, m, self.muscles, self.max_isometric_force_n, self.optimal_fiber_length_m,
                            self.tendon_slack_length_m)
        self.pennation_at_optimal_rad = np.array(
            [mu.getPennationAngleAtOptimalFiberLength() for mu in muscles])
        self.max_contraction_velocity_l0_s = np.array(
            [mu.getMaxContractionVelocity() for mu in muscles])
        self.min_fiber_length_m = np.array([mu.getMinimumFiberLength() for mu in muscles])
        self.min_control = np.array([mu.getMinControl() for mu in muscles])
        self.max_control = np.array([mu.getMaxControl() for mu in muscles])
        self.fiber_damping = np.array([mu.getFiberDamping() for mu in muscles])
        self._fal = [mu.getActiveForceLengthCurve() for mu in muscles]
        self._fv = [mu.getForceVelocityCurve() for mu in muscles]
        self._fpe = [mu.getFiberForceLengthCurve() for mu in muscles]
        #: Muscle "width" l_opt·sin α₀ of the fixed-width pennation model (m).
        self._height = self.optimal_fiber_length_m * np.sin(self.pennation_at_optimal_rad)

        crossing = self._probe_crossings()                         # (m, K) bool
        free = ~self.coordinate_locked & ~self.coordinate_dependent
        if actuated is None:
            use = crossing.any(axis=0) & free
            self.dofs = tuple(n for n, u in zip(self.coordinate_names, use) if u)
        else:
            self.dofs = self._resolve_coordinates(actuated, free)
        self._dof_idx = np.array([self.coordinate_names.index(d) for d in self.dofs], dtype=int)
        self.crosses = crossing[:, self._dof_idx]                  # (m, k) bool
        if not self.dofs:
            raise DataError("no muscle crosses any unlocked coordinate", file=self.path)
        # Every moving coordinate some muscle crosses: they all enter the lengthening velocity.
        moving = [j for j in range(len(self._coords)) if free[j] and crossing[:, j].any()]
        self._vel_idx = np.array(sorted(set(moving) | set(self._dof_idx.tolist())), dtype=int)
        self._vel_crosses = crossing[:, self._vel_idx]
        self._dof_in_vel = np.array([int(np.flatnonzero(self._vel_idx == j)[0]) for j in self._dof_idx])
        self.slow_twitch_fraction = self._slow_twitch_ratios()
        self._cache: dict[str, OpenSimGeometry] = {}

    def _resolve_coordinates(self, actuated, free: np.ndarray) -> tuple[str, ...]:
        """Coordinate names to balance: full names, or base names (``hip_flexion``) expanded to the
        model's ``_r``/``_l`` coordinates; locked and coupled (dependent) ones are refused."""
        out: list[str] = []
        for a in actuated:
            a = str(a).strip()
            if a in self.coordinate_names:
                names = [a]
            else:
                names = [f"{a}_{s}" for s in ("r", "l") if f"{a}_{s}" in self.coordinate_names]
            if not names:
                raise DataError(f"unknown coordinate {a!r} (model coordinates: "
                                f"{', '.join(self.coordinate_names)})", file=self.path, field=a)
            for n in names:
                j = self.coordinate_names.index(n)
                if self.coordinate_locked[j]:
                    raise DataError("coordinate is locked in the model: nothing to balance",
                                    file=self.path, field=n)
                if self.coordinate_dependent[j]:
                    raise DataError(f"coordinate is coupled to {self.couplings.get(n, 'another')!r} by a "
                                    "constraint: balance the independent coordinate", file=self.path, field=n)
                if n not in out:
                    out.append(n)
        # keep the model's coordinate order
        return tuple(n for n in self.coordinate_names if n in out)

    # ------------------------------------------------------------------ evaluation
    def _set_pose(self, q: np.ndarray) -> None:
        s = self._state
        for c, v, locked, dep in zip(self._coords, q, self.coordinate_locked, self.coordinate_dependent):
            if not (locked or dep):
                c.setValue(s, float(v), False)
        if self._couplers:
            osim = opensim_module()
            for dep, ind, fn in self._couplers:
                x = osim.Vector(len(ind), 0.0)
                for j, i in enumerate(ind):
                    x.set(j, float(q[i]))
                self._coords[dep].setValue(s, float(fn.calcValue(x)), False)
        if self._assemble:
            self._model.assemble(s)
        self._model.realizePosition(s)

    def _lengths(self, which=None) -> np.ndarray:
        s = self._state
        muscles = self._muscles if which is None else [self._muscles[i] for i in which]
        return np.array([mu.getLength(s) for mu in muscles])

    def _lengths_and_dldq(self, q: np.ndarray, idx: np.ndarray, crossing: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
        """L (m,) at pose q (all coordinates) and ∂L/∂q (m, len(idx)) by central differences.

        ``crossing`` (m, len(idx)) bool: evaluate only the muscles that cross each coordinate (the
        others' ∂L/∂q is set to 0), which cuts the path-length evaluations about 3× for gait10dof.
        """
        self._set_pose(q)
        length = self._lengths()
        d = np.zeros((length.size, idx.size))
        for col, j in enumerate(idx):
            which = None if crossing is None else np.flatnonzero(crossing[:, col])
            if which is not None and which.size == 0:
                continue
            qp = q.copy()
            qp[j] += FD_STEP
            self._set_pose(qp)
            lp = self._lengths(which)
            qp[j] -= 2 * FD_STEP
            self._set_pose(qp)
            lm = self._lengths(which)
            if which is None:
                d[:, col] = (lp - lm) / (2 * FD_STEP)
            else:
                d[which, col] = (lp - lm) / (2 * FD_STEP)
        return length, d

    def _probe_crossings(self) -> np.ndarray:
        """(m, K) bool: |∂L/∂q| above both thresholds (absolute and relative to the muscle's largest,
        see :data:`CROSSING_RELATIVE`) at any probe pose; rotational coordinates offset by
        :data:`PROBE_OFFSETS_RAD`, clipped to their range."""
        cand = np.flatnonzero(~self.coordinate_locked & ~self.coordinate_dependent)
        mags = []
        lo = np.array([c.getRangeMin() for c in self._coords])
        hi = np.array([c.getRangeMax() for c in self._coords])
        for off in PROBE_OFFSETS_RAD:
            q = self.coordinate_default.copy()
            rot = self.coordinate_rotational
            q[rot] = np.clip(q[rot] + off, lo[rot], hi[rot])
            _, d = self._lengths_and_dldq(q, cand)
            mags.append(np.abs(d))
        mag = np.max(mags, axis=0)                                          # (m, len(cand))
        largest = mag.max(axis=1, keepdims=True)
        out = np.zeros((len(self._muscles), len(self._coords)), dtype=bool)
        out[:, cand] = (mag > CROSSING_THRESHOLD_M) & (mag > CROSSING_RELATIVE * largest)
        return out

    def _slow_twitch_ratios(self) -> np.ndarray:
        """Slow-twitch ratios: the model's own Umberger2010 probe if it has one, else the
        Gait10dof18musc table (:data:`GAIT10DOF_SLOW_TWITCH_RATIO`), else 0.5."""
        osim = opensim_module()
        from_probe: dict[str, float] = {}
        probes = self._model.getProbeSet()
        for i in range(probes.getSize()):
            pr = osim.Umberger2010MuscleMetabolicsProbe.safeDownCast(probes.get(i))
            if pr is None:
                continue
            ps = pr.get_Umberger2010MuscleMetabolicsProbe_MetabolicMuscleParameterSet()
            for k in range(ps.getSize()):
                par = ps.get(k)
                from_probe[par.getName()] = float(par.get_ratio_slow_twitch_fibers())
        out = []
        for name in self.muscles:
            base = name[:-2] if name.endswith(("_r", "_l")) else name
            out.append(from_probe.get(name, GAIT10DOF_SLOW_TWITCH_RATIO.get(base, DEFAULT_SLOW_TWITCH_RATIO)))
        return np.array(out, dtype=float)

    def apply_couplings(self, q: np.ndarray, qd: np.ndarray | None = None) -> None:
        """Fill the dependent (coupled) coordinates of (n, K) arrays in place from their coupling
        functions: value f(x), speed Σ ∂f/∂x_j · ẋ_j."""
        if not self._couplers:
            return
        osim = opensim_module()
        for dep, ind, fn in self._couplers:
            for i in range(q.shape[0]):
                x = osim.Vector(len(ind), 0.0)
                for j, c in enumerate(ind):
                    x.set(j, float(q[i, c]))
                q[i, dep] = fn.calcValue(x)
                if qd is not None:
                    qd[i, dep] = sum(fn.calcDerivative(osim.StdVectorInt([j]), x) * qd[i, c]
                                     for j, c in enumerate(ind))

    def coupling_slopes(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """∂f/∂x (n,) of each single-independent coupler at the frames q (n, K), by dependent name."""
        osim = opensim_module()
        out = {}
        for dep, ind, fn in self._couplers:
            if len(ind) != 1:
                continue
            out[self.coordinate_names[dep]] = np.array(
                [fn.calcDerivative(osim.StdVectorInt([0]), osim.Vector(1, float(x))) for x in q[:, ind[0]]])
        return out

    def coordinate_frames(self, values: dict[str, np.ndarray], n: int | None = None) -> np.ndarray:
        """(n, K) array over all model coordinates from ``{name: (n,) array}``; absent
        coordinates are held at their default value."""
        lengths = {np.asarray(v).shape[0] for v in values.values()}
        if n is None:
            if len(lengths) != 1:
                raise DataError(f"coordinate arrays of different lengths {sorted(lengths)}",
                                field="coordinates")
            n = lengths.pop()
        q = np.tile(self.coordinate_default, (n, 1))
        for name, v in values.items():
            if name not in self.coordinate_names:
                raise DataError(f"not a coordinate of the model ({', '.join(self.coordinate_names)})",
                                file=self.path, field=name)
            q[:, self.coordinate_names.index(name)] = np.asarray(v, float)
        self.apply_couplings(q)
        return q

    def geometry(self, q: np.ndarray, qdot: np.ndarray | None = None) -> OpenSimGeometry:
        """Geometry and rigid-tendon force capacity at n frames.

        ``q``, ``qdot``: (n, K) over :attr:`coordinate_names` (rad or m; rad/s or m/s; qdot None =
        0). Results are cached per (q, qdot) content: a grid over one trial computes them once.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        K = len(self.coordinate_names)
        if q.ndim != 2 or q.shape[1] != K:
            raise DataError(f"expected coordinates of shape (n, {K}), got {q.shape}", field="q")
        qd = np.zeros_like(q) if qdot is None else np.asarray(qdot, dtype=float)
        if qd.shape != q.shape:
            raise DataError(f"speeds shape {qd.shape} != coordinates shape {q.shape}", field="qdot")
        for name, a in (("q", q), ("qdot", qd)):
            bad = np.argwhere(~np.isfinite(a))
            if bad.size:
                r, c = bad[0]
                raise DataError("non-finite value", field=f"{name}:{self.coordinate_names[c]}",
                                row=int(r))
        key = hashlib.sha1(q.tobytes() + qd.tobytes()).hexdigest()
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        if self.moment_arms == "opensim":
            geo = self._geometry_opensim(q, qd)
            if len(self._cache) > 32:
                self._cache.clear()
            self._cache[key] = geo
            return geo
        n, nm, kv = q.shape[0], len(self.muscles), self._vel_idx.size
        length = np.empty((n, nm))
        dldq = np.empty((n, nm, kv))
        for f in range(n):
            length[f], dldq[f] = self._lengths_and_dldq(q[f].copy(), self._vel_idx, self._vel_crosses)
        # Every moving coordinate a muscle crosses enters its lengthening velocity, balanced or not
        # (e.g. hip adduction when only the sagittal coordinates are balanced).
        velocity = np.einsum("nmk,nk->nm", dldq, qd[:, self._vel_idx])
        geo = self._forces(length, velocity, -dldq[:, :, self._dof_in_vel])
        if len(self._cache) > 32:
            self._cache.clear()
        self._cache[key] = geo
        return geo

    def _geometry_opensim(self, q: np.ndarray, qd: np.ndarray) -> OpenSimGeometry:
        """Moment arms from ``Muscle.computeMomentArm`` (the generalized force of a unit path
        tension: what OpenSim's dynamics apply) and lengthening speeds from
        ``getLengtheningSpeed``, per frame; only crossing (muscle, coordinate) pairs are evaluated."""
        q = q.copy()
        qd = qd.copy()
        self.apply_couplings(q, qd)
        s = self._state
        n, nm, k = q.shape[0], len(self.muscles), self._dof_idx.size
        length = np.empty((n, nm))
        velocity = np.empty((n, nm))
        arm = np.zeros((n, nm, k))
        pairs = [(i, c, self._coords[int(j)]) for c, j in enumerate(self._dof_idx)
                 for i in np.flatnonzero(self.crosses[:, c])]
        for f in range(n):
            self._set_pose(q[f])
            for c, v, locked in zip(self._coords, qd[f], self.coordinate_locked):
                if not locked:
                    c.setSpeedValue(s, float(v))
            self._model.realizeVelocity(s)
            for i, mu in enumerate(self._muscles):
                length[f, i] = mu.getLength(s)
                velocity[f, i] = mu.getLengtheningSpeed(s)
            for i, c, coord in pairs:
                arm[f, i, c] = self._muscles[i].computeMomentArm(s, coord)
        return self._forces(length, velocity, arm)

    def _curve(self, curves, x: np.ndarray) -> np.ndarray:
        out = np.empty_like(x)
        for i, c in enumerate(curves):
            col = x[:, i]
            out[:, i] = [c.calcValue(float(v)) for v in col]
        return out

    def passive_multiplier(self, norm_fiber_length: np.ndarray) -> np.ndarray:
        """Millard passive fibre force–length multiplier f_PE(l̃) (n, m), dimensionless."""
        return self._curve(self._fpe, np.atleast_2d(np.asarray(norm_fiber_length, float)))

    def _forces(self, length: np.ndarray, velocity: np.ndarray, moment_arm: np.ndarray) -> OpenSimGeometry:
        lopt, f0 = self.optimal_fiber_length_m, self.max_isometric_force_n
        x = length - self.tendon_slack_length_m
        lm_raw = np.sqrt(x * x + self._height**2)
        lm = np.maximum(lm_raw, self.min_fiber_length_m)
        cos_a = np.sqrt(np.clip(1.0 - (self._height / lm) ** 2, 0.0, 1.0))
        vm = velocity * cos_a                       # rigid tendon: v_m = v_MT cos α (true angle)
        l_norm = lm / lopt
        if self.pennation == "opensim_so":
            # OpenSim's calcActiveFiberForceAlongTendon: calcPennationAngle(l̃) (see PENNATION_MODES)
            cos_proj = np.sqrt(np.clip(1.0 - (self._height / l_norm) ** 2, 0.0, 1.0))
        else:
            cos_proj = cos_a
        v_norm = vm / (lopt * self.max_contraction_velocity_l0_s)
        fal = self._curve(self._fal, l_norm)
        fv = self._curve(self._fv, v_norm)
        fpe = self._curve(self._fpe, l_norm)
        passive = f0 * fpe * cos_a if self.passive else np.zeros_like(lm)
        if self.damping:
            passive = passive + f0 * self.fiber_damping * v_norm * cos_a
        return OpenSimGeometry(
            length_m=length, velocity_m_s=velocity, moment_arm_m=moment_arm,
            norm_fiber_length=l_norm, norm_fiber_velocity=vm / lopt,
            # OpenSim returns no active force at or below the minimum fibre length.
            active_force_n=np.where(lm_raw > self.min_fiber_length_m, f0 * fal * fv * cos_proj, 0.0),
            passive_force_n=passive,
            fiber_length_m=lm, fiber_velocity_m_s=vm, cos_pennation=cos_a,
            active_force_length_multiplier=fal, force_velocity_multiplier=fv)

    # ------------------------------------------------------------------ API cross-checks
    def api_moment_arm_m(self, q: np.ndarray, muscle: int, dof: int) -> float:
        """OpenSim's own ``Muscle.computeMomentArm`` at pose q (for tests and docs)."""
        self._set_pose(np.asarray(q, float))
        coord = self._coords[int(self._dof_idx[dof])]
        return float(self._muscles[muscle].computeMomentArm(self._state, coord))

    def api_inextensible_active_force_n(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """OpenSim's ``calcInextensibleTendonActiveFiberForce(s, 1)`` per muscle at (q, q̇): what
        OpenSim's StaticOptimization uses as each muscle's force per unit activation."""
        s = self._state
        self._set_pose(np.asarray(q, float))
        for c, v, locked in zip(self._coords, qdot, self.coordinate_locked):
            if not locked:
                c.setSpeedValue(s, float(v))
        self._model.realizeVelocity(s)
        return np.array([mu.calcInextensibleTendonActiveFiberForce(s, 1.0) for mu in self._muscles])

    def info(self) -> dict:
        """Summary: coordinates, actuated dofs, muscles and parameters."""
        return {
            "model": self.name, "file": self.path, "opensim_version": self.opensim_version,
            "coordinates": list(self.coordinate_names), "dofs": list(self.dofs),
            "locked": [n for n, lk in zip(self.coordinate_names, self.coordinate_locked) if lk],
            "coupled": dict(self.couplings), "strength_scale": self.strength_scale,
            "muscles": list(self.muscles),
            "crosses": {mu: [d for d, c in zip(self.dofs, row) if c]
                        for mu, row in zip(self.muscles, self.crosses)},
            "max_isometric_force_n": dict(zip(self.muscles, self.max_isometric_force_n.tolist())),
            "optimal_fiber_length_m": dict(zip(self.muscles, self.optimal_fiber_length_m.tolist())),
            "tendon_slack_length_m": dict(zip(self.muscles, self.tendon_slack_length_m.tolist())),
            "pennation_at_optimal_rad": dict(zip(self.muscles, self.pennation_at_optimal_rad.tolist())),
            "slow_twitch_fraction": dict(zip(self.muscles, self.slow_twitch_fraction.tolist())),
        }


def get_opensim_model(path: str | os.PathLike, actuated: tuple[str, ...] | None = None,
                      pennation: str = "opensim_so", passive: bool = False,
                      strength_scale: float = 1.0, moment_arms: str = "opensim",
                      damping: bool = False) -> OpenSimModel:
    """The model at ``path``, built once per process (keyed on the resolved path, its
    modification time and the options)."""
    p = Path(path).resolve()
    if not p.is_file():
        raise FileNotFoundError(f"{path}: OpenSim model file not found")
    return _cached(str(p), p.stat().st_mtime_ns, tuple(actuated) if actuated else None,
                   pennation, bool(passive), float(strength_scale), moment_arms, bool(damping))


@functools.lru_cache(maxsize=8)
def _cached(path: str, mtime_ns: int, actuated: tuple[str, ...] | None, pennation: str,
            passive: bool, strength_scale: float = 1.0, moment_arms: str = "opensim",
            damping: bool = False) -> OpenSimModel:
    return OpenSimModel(path, actuated, pennation=pennation, passive=passive, strength_scale=strength_scale,
                        moment_arms=moment_arms, damping=damping)


def analyze_tool_coordinates(model: OpenSimModel, ik_path: str | Path, times_s: np.ndarray,
                             cutoff_hz: float = COORDINATE_CUTOFF_HZ) -> tuple[np.ndarray, np.ndarray]:
    """(q, q̇) at ``times_s`` over ``model.coordinate_names`` as OpenSim's AnalyzeTool makes them:
    pad, IIR low-pass at ``cutoff_hz``, degrees → rad, 5th-order GCV splines (value, derivative)."""
    osim = opensim_module()
    sto = osim.Storage(str(ik_path))
    sto.pad(sto.getSize() // 2)
    if cutoff_hz and cutoff_hz > 0:
        sto.lowpassIIR(float(cutoff_hz))
    if sto.isInDegrees():
        model._model.getSimbodyEngine().convertDegreesToRadians(sto)
    splines = osim.GCVSplineSet(5, sto)
    names = model.coordinate_names
    missing = [c for c in names if splines.getIndex(c) < 0]
    q = np.tile(model.coordinate_default, (len(times_s), 1))
    qd = np.zeros_like(q)
    deriv = osim.StdVectorInt([0])
    for j, c in enumerate(names):
        if c in missing:
            continue
        f = splines.get(c)
        for i, t in enumerate(times_s):
            x = osim.Vector(1, float(t))
            q[i, j] = f.calcValue(x)
            qd[i, j] = f.calcDerivative(deriv, x)
    model.apply_couplings(q, qd)
    return q, qd
