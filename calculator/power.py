"""Actuator power figures, regeneration and transmission (docs/calculator.md#formulas).

All power figures are W per kg of body mass (without backpack), each joint's figure the sum of the
left and right actuators (twice the single averaged leg), as in the store (``simulations``).
Functions are pure and broadcast over numpy arrays; NaN (a quantity the source lacks) propagates.
"""

from __future__ import annotations

import numpy as np


def power_with_regeneration_w_per_kg(abs_power_w_per_kg, neg_power_w_per_kg, eta):
    """Power consumption of one actuator with regeneration, mean|P| − η·p⁻.

    Parameters
    ----------
    abs_power_w_per_kg : array_like
        Average absolute power mean|P| [W/kg].
    neg_power_w_per_kg : array_like
        Mean negative (regenerable) power p⁻, a positive number [W/kg].
    eta : float
        Regeneration efficiency η [-] (bounds: ``regen_efficiency`` of the parameter table).

    Returns
    -------
    ndarray
        Power consumption [W/kg].

    References
    ----------
    The reference study (Bonab et al. 2021); docs/calculator.md#formulas.
    """
    return np.asarray(abs_power_w_per_kg, float) - eta * np.asarray(neg_power_w_per_kg, float)


def pos_power_w_per_kg(pos_power_w_per_kg, abs_power_w_per_kg, neg_power_w_per_kg):
    """Mean positive power p⁺, filled where missing from the identity mean|P| = p⁺ + p⁻."""
    pos = np.asarray(pos_power_w_per_kg, float)
    derived = np.asarray(abs_power_w_per_kg, float) - np.asarray(neg_power_w_per_kg, float)
    return np.where(np.isnan(pos), derived, pos)


def abs_power_w_per_kg(abs_power, pos_power, neg_power):
    """Average absolute power mean|P|, filled where missing from p⁺ + p⁻."""
    a = np.asarray(abs_power, float)
    return np.where(np.isnan(a), np.asarray(pos_power, float) + np.asarray(neg_power, float), a)


def auto_transmission_ratio(torque_limit_nm, motor_peak_torque_nm):
    """Transmission ratio N = T_limit / T_m, dimensionless (docs/calculator.md#formulas)."""
    return np.asarray(torque_limit_nm, float) / motor_peak_torque_nm


def reflected_inertia_kg_m2(rotor_inertia_kg_m2, ratio):
    """Rotor inertia reflected to the output of a gearbox of ratio N: I_m·N² (kg·m²)."""
    return rotor_inertia_kg_m2 * np.asarray(ratio, float) ** 2
