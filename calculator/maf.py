"""Modified augmentation factor (MAF), W/kg (docs/calculator.md#formulas).

After Mooney, Rouse, Herr (2014) "Autonomous exoskeleton reduces metabolic cost of human walking
during load carriage", J NeuroEng Rehabil 11:80 (augmentation factor), with the inertia terms of
the reference study (Bonab et al. 2021):

    MAF = (p⁺ + p_disp)/η_m − Σ_i β_i m_i/M − Σ_j γ_j I_j/M
    p_disp = (p⁻ − p⁺) if p⁺ < p⁻ else 0

η_m = 0.41 (muscle efficiency of positive work), β (foot, shank, thigh, waist) = 14.8, 5.6, 5.6,
3.3 W/kg, γ (foot, shank, thigh) = 47.22, 27.78, 125.07 W/(kg·m²); p⁺, p⁻ device figures (hip +
knee, both legs, W/kg); m_i (kg) and I_j (kg·m², about the hip) both sides; M body mass (kg).

Regeneration (our definition, documented in docs/calculator.md): a device that absorbs more than it
delivers (p⁻ > p⁺) dissipates p⁻ − p⁺ as heat; with regeneration of efficiency η that surplus is
stored and can be returned to the wearer as positive power, so the dissipated term becomes
p_disp(η) = (1 + η)·max(0, p⁻ − p⁺). Energy absorbed by a non-dissipating design (p⁺ ≥ p⁻) is
already reused by its own positive work (it lowers the battery draw, see
:func:`calculator.power.power_with_regeneration_w_per_kg`, but not the power delivered to the
wearer), so its MAF is unchanged. At η = 0 this is the reference study's formula.
"""

from __future__ import annotations

import numpy as np

MUSCLE_EFFICIENCY = 0.41                   #: η_m (Mooney 2014)
BETA_W_PER_KG = {"foot": 14.8, "shank": 5.6, "thigh": 5.6, "waist": 3.3}   #: per kg carried
GAMMA_W_PER_KG_M2 = {"foot": 47.22, "shank": 27.78, "thigh": 125.07}       #: per kg·m²


def dissipated_power_w_per_kg(pos_w_per_kg, neg_w_per_kg, eta=0.0):
    """p_disp(η) = (1 + η)·(p⁻ − p⁺) where p⁺ < p⁻, else 0 (W/kg). NaN propagates."""
    pos = np.asarray(pos_w_per_kg, float)
    neg = np.asarray(neg_w_per_kg, float)
    surplus = neg - pos
    return np.where(np.isnan(surplus), np.nan, (1.0 + eta) * np.where(surplus > 0, surplus, 0.0))


def carrying_cost_w_per_kg(masses_kg, inertias_kg_m2, body_mass_kg):
    """Carrying cost of the MAF, Σ β_i m_i/M + Σ γ_j I_j/M.

    Parameters
    ----------
    masses_kg : dict of str to array_like
        Segment ('foot', 'shank', 'thigh', 'waist') → device mass there, both sides [kg].
    inertias_kg_m2 : dict of str to array_like
        Segment ('foot', 'shank', 'thigh') → added inertia about the hip, both sides [kg·m²].
    body_mass_kg : array_like
        Body mass M of the trial [kg].

    Returns
    -------
    ndarray
        Carrying cost [W/kg].

    References
    ----------
    Mooney LM, Rouse EJ, Herr HM (2014) J NeuroEng Rehabil 11:80; the reference study's inertia
    terms (docs/calculator.md#formulas, "MAF").
    """
    cost = 0.0
    for seg, m in masses_kg.items():
        cost = cost + BETA_W_PER_KG[seg] * np.asarray(m, float)
    for seg, i in inertias_kg_m2.items():
        cost = cost + GAMMA_W_PER_KG_M2[seg] * np.asarray(i, float)
    return cost / np.asarray(body_mass_kg, float)


def maf_w_per_kg(pos_w_per_kg, neg_w_per_kg, carrying_cost, eta=0.0,
                 muscle_efficiency=MUSCLE_EFFICIENCY):
    """Modified augmentation factor, MAF = (p⁺ + p_disp(η))/η_m − carrying cost.

    Parameters
    ----------
    pos_w_per_kg, neg_w_per_kg : array_like
        Device mean positive power p⁺ and mean negative power p⁻ (a positive number), hip + knee,
        both legs [W/kg].
    carrying_cost : array_like
        :func:`carrying_cost_w_per_kg` [W/kg].
    eta : float
        Regeneration efficiency η [-] (module docstring: our definition).
    muscle_efficiency : float
        η_m, muscle efficiency of positive work [-].

    Returns
    -------
    ndarray
        MAF [W/kg]; positive = the device should save more than carrying it costs.

    References
    ----------
    Mooney LM, Rouse EJ, Herr HM (2014) J NeuroEng Rehabil 11:80; the reference study's inertia
    terms (docs/calculator.md#formulas, "MAF").
    """
    pos = np.asarray(pos_w_per_kg, float)
    return (pos + dissipated_power_w_per_kg(pos, neg_w_per_kg, eta)) / muscle_efficiency - carrying_cost
