"""Physics checks of the joint reactions on real frames (used by scripts/validate_reactions.py;
tests/solver/test_reactions.py checks the same identities with its own code).

Each function returns the largest residual (N, or N·m for generalized forces) of one identity:

- :func:`mujoco_rne_difference_n` — muscles off: our intersegmental force vs MuJoCo's recursive
  Newton–Euler (``mj_rnePostConstraint``) on the same motion, GRF and masses;
- :func:`newton_third_law_residual_n` — each body's balance closes with the reactions of the
  joints around it (femur, patella, tibia + foot), with given muscle tensions;
- :func:`virtual_work_residual_nm` — the path-segment forces of each muscle produce the
  generalized force of MuJoCo's tendon Jacobian, Σ Jᵀf = −T ∂L/∂q (wrap points on the right bodies);
- :func:`single_muscle_hand_residual_n` — one muscle's reaction contribution vs a hand
  calculation from MuJoCo's site positions on frames where it wraps nothing.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from exopareto.datasets.trial import Trial

from . import reactions as R
from .model import MuscleModel, PathGeometry


def _extra_angles(model: MuscleModel, trial: Trial) -> dict:
    """The model's angle inputs beyond hip flexion and knee (``ankle_rad``, ``hip_adduction_rad``,
    ``hip_rotation_rad``: rad, (n,)) where the variant solves them, else {} (held at the variant's
    angles). The trial must be the one the variant solved (``simulate.trial_for_variant``: with the
    estimated ankle / frontal hip where the data has none)."""
    from .simulate import _path_kwargs

    out = _path_kwargs(trial, model.variant)
    missing = [k for k, v in out.items() if v is None]
    if missing:
        raise ValueError(f"variant {model.variant} solves {', '.join(missing)}: pass the trial with them "
                         "(solver.simulate.trial_for_variant)")
    return out


def set_posture(model: MuscleModel, trial: Trial, k: int) -> None:
    """Set the model's posture to frame k of the trial: hip, knee and, where the variant solves them,
    the ankle and the frontal hip."""
    extra = _extra_angles(model, trial)
    ankle = extra.get("ankle_rad")
    frontal = (np.array([extra["hip_adduction_rad"][k], extra["hip_rotation_rad"][k]])
               if "hip_adduction_rad" in extra else None)
    model._set_posture(trial.hip_flexion_rad[k], trial.knee_angle_rad[k], None if ankle is None else ankle[k], frontal)


def rne_motion_kwargs(model: MuscleModel, trial: Trial) -> dict:
    """Keyword arguments of ``MuscleModel.interaction_forces_mujoco`` for the coordinates beyond hip
    and knee: each solved angle (rad), its speed (rad/s) and its acceleration (rad/s², the exact
    periodic second derivative, as for the COM paths)."""
    from .simulate import _ankle_kwargs

    out = dict(_ankle_kwargs(trial, model.variant))
    for key in [k for k in out if k.endswith("_rad")]:
        out[key[:-len("_rad")] + "_acc_rad_s2"] = R.periodic_second_derivative(
            np.asarray(out[key], float), trial.cycle_duration_s)
    return out


def mujoco_rne_difference_n(model: MuscleModel, trial: Trial, path: PathGeometry) -> tuple[float, float]:
    """(max |ours − MuJoCo|, max |MuJoCo|) over frames, joints and axes, N (world frame)."""
    same = dataclasses.replace(trial, body_mass_kg=path.model_mass_kg)
    ours = R.reaction_geometry(same, path)
    ext = np.zeros((trial.n_frames, len(path.bodies), 3))
    ext[:, path.bodies.index(R.GRF_BODY)] = ours.grf_world_n
    acc = [R.periodic_second_derivative(q, trial.cycle_duration_s) for q in (trial.hip_flexion_rad, trial.knee_angle_rad)]
    _extra_angles(model, trial)
    ref = model.interaction_forces_mujoco(trial.hip_flexion_rad, trial.knee_angle_rad, trial.hip_flexion_speed_rad_s,
                                          trial.knee_angle_speed_rad_s, acc[0], acc[1], ext,
                                          **rne_motion_kwargs(model, trial))
    jb = [path.bodies.index(R.DISTAL_BODY[j]) for j in R.JOINTS]
    return float(np.abs(ours.intersegmental_world_n - ref[:, jb]).max()), float(np.abs(ref[:, jb]).max())


def newton_third_law_residual_n(geo: R.ReactionGeometry, tension_n: np.ndarray) -> tuple[float, float]:
    """(max body-balance residual, max |reaction|), N, for tensions (c, n, m)."""
    world = R.joint_reactions_world(geo, tension_n)
    t = np.asarray(tension_n, float)
    t = t[None] if t.ndim == 2 else t
    b = {name: i for i, name in enumerate(geo.bodies)}
    mus = np.einsum("cnm,nmbd->cnbd", t, geo.body_unit_force)
    grav = geo.segment_mass_kg[None, :, None] * (geo.gravity_m_s2[None, None, :] - geo.com_acc_m_s2)
    hip, knee, pf = world[:, :, 0], world[:, :, 1], world[:, :, 2]
    femur = hip - knee - pf + mus[:, :, b["femur_r"]] + grav[None, :, b["femur_r"]]
    patella = pf + mus[:, :, b["patella_r"]] + grav[None, :, b["patella_r"]]
    shank = knee + geo.grf_world_n[None] + sum(
        mus[:, :, b[n]] + grav[None, :, b[n]] for n in ("tibia_r", "talus_r", "calcn_r", "toes_r"))
    worst = max(float(np.abs(r).max()) for r in (femur, patella, shank))
    return worst, float(np.abs(world).max())


def virtual_work_residual_nm(model: MuscleModel, trial: Trial, path: PathGeometry, step: int = 25) -> float:
    """max over muscles and every ``step``-th frame of |Σ Jᵀf + ∂L/∂q| per N of tension (m)."""
    import mujoco

    m = model.mj_model
    data = mujoco.MjData(m)
    bid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in path.bodies]
    jacp = np.zeros((3, m.nv))
    worst = 0.0
    for k in range(0, trial.n_frames, step):
        set_posture(model, trial, k)
        data.qpos[:] = model._data.qpos
        mujoco.mj_kinematics(m, data)
        mujoco.mj_comPos(m, data)
        mujoco.mj_tendon(m, data)
        for i, a in enumerate(model.actuator_ids):
            t = m.actuator_trnid[a, 0]
            q = np.zeros(m.nv)
            npts = path.n_points[k, i]
            pts, bodies = path.point_m[k, i, :npts], path.point_body[k, i, :npts]
            for p in range(npts - 1):
                if bodies[p] == bodies[p + 1]:
                    continue
                u = (pts[p + 1] - pts[p]) / np.linalg.norm(pts[p + 1] - pts[p])
                for pt, body, f in ((pts[p], bodies[p], u), (pts[p + 1], bodies[p + 1], -u)):
                    mujoco.mj_jac(m, data, jacp, None, pt, bid[body])
                    q += jacp.T @ f
            ten_j = np.zeros(m.nv)
            adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
            ten_j[m.ten_J_colind[adr:adr + nnz]] = data.ten_J[adr:adr + nnz]
            worst = max(worst, float(np.abs(q + ten_j).max()))
    return worst


def single_muscle_hand_residual_n(model: MuscleModel, trial: Trial, path: PathGeometry, geo: R.ReactionGeometry,
                                  muscle: str, tension_n: float = 1000.0) -> tuple[float, int]:
    """(max |ours − hand| over joints and directions, frames checked) for one muscle at
    ``tension_n``, on the frames where its path is its sites only (no active wrap)."""
    import mujoco

    m = model.mj_model
    data = mujoco.MjData(m)
    i = model.muscles.index(muscle)
    t = m.actuator_trnid[model.actuator_ids[i], 0]
    sites = [int(m.wrap_objid[w]) for w in range(m.tendon_adr[t], m.tendon_adr[t] + m.tendon_num[t])
             if m.wrap_type[w] == mujoco.mjtWrap.mjWRAP_SITE]
    frames = np.flatnonzero(path.n_points[:, i] == len(sites))
    tension = np.zeros((trial.n_frames, len(model.muscles)))
    tension[:, i] = tension_n
    _, muscle_part = R.joint_reactions(geo, tension)
    subtree_names = {j: [b for b, inside in zip(geo.bodies, geo.subtree[jj]) if inside]
                     for jj, j in enumerate(R.JOINTS)}
    worst = 0.0
    for k in frames:
        set_posture(model, trial, k)
        data.qpos[:] = model._data.qpos
        mujoco.mj_kinematics(m, data)
        pos = data.site_xpos[sites]
        body = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.site_bodyid[s]) for s in sites]
        force: dict[str, np.ndarray] = {}
        for p in range(len(sites) - 1):
            if body[p] == body[p + 1]:
                continue
            u = (pos[p + 1] - pos[p]) / np.linalg.norm(pos[p + 1] - pos[p])
            force[body[p]] = force.get(body[p], np.zeros(3)) + tension_n * u
            force[body[p + 1]] = force.get(body[p + 1], np.zeros(3)) - tension_n * u
        for jj, joint in enumerate(R.JOINTS):
            on = sum((force.get(b, np.zeros(3)) for b in subtree_names[joint]), np.zeros(3))
            xmat = data.xmat[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, R.DISTAL_BODY[joint])].reshape(3, 3)
            local = xmat.T @ (-on)
            hand = np.array([local[0], -local[1], local[2]])
            worst = max(worst, float(np.abs(muscle_part[0, k, jj] - hand).max()))
    return worst, int(frames.size)
