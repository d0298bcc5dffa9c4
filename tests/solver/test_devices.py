"""Device kinematics by virtual work (docs/solver.md#devices). Synthetic arrays made in the test (random
joint torques and speeds) exercise identities that must hold for any input."""

import numpy as np
import pytest

from exopareto.solver import devices


@pytest.fixture
def rng():
    return np.random.default_rng(42)


def test_bi_knee_actuator_angle_is_shank_relative_to_torso():
    # knee flexion positive: shank angle relative to torso = hip flexion − knee flexion
    phi = devices.actuator_angles_rad("bi", np.array([0.3]), np.array([0.5]))
    assert phi[0, 0] == pytest.approx(0.3)
    assert phi[0, 1] == pytest.approx(0.3 - 0.5)
    assert np.allclose(devices.actuator_angles_rad("mono", 0.3, 0.5), [0.3, 0.5])


def test_bi_reproduces_any_mono_joint_torque_with_equal_total_power(rng):
    tau_mono = rng.normal(0, 40, (1000, 2))           # synthetic actuator torques, N·m
    qdot = rng.normal(0, 3, (1000, 2))                 # synthetic joint speeds, rad/s
    Q = devices.generalized_forces_nm("mono", tau_mono)
    assert np.allclose(Q, tau_mono)                    # mono: Q = τ
    tau_bi = devices.actuator_torques_for_joint_torques("bi", Q)
    assert np.allclose(devices.generalized_forces_nm("bi", tau_bi), Q)   # τ_bi = A⁻ᵀ Q reproduces Q
    p_mono = devices.actuator_powers_w(tau_mono, devices.actuator_speeds_rad_s("mono", qdot[:, 0], qdot[:, 1]))
    p_bi = devices.actuator_powers_w(tau_bi, devices.actuator_speeds_rad_s("bi", qdot[:, 0], qdot[:, 1]))
    # conservation: total actuator power = Qᵀ q̇ for both devices, at every frame
    assert np.allclose(p_mono.sum(1), (Q * qdot).sum(1))
    assert np.allclose(p_bi.sum(1), (Q * qdot).sum(1))
    # but the per-actuator powers differ
    assert not np.allclose(p_mono, p_bi)


def test_bi_torque_mapping_explicit():
    # bi: Q_hip = τ_h + τ_k, Q_knee = −τ_k (knee actuator on the torso pulls the shank)
    Q = devices.generalized_forces_nm("bi", np.array([10.0, 4.0]))
    assert np.allclose(Q, [14.0, -4.0])


def test_unknown_device_is_refused():
    with pytest.raises(ValueError, match="device"):
        devices.actuator_jacobian("tri")
