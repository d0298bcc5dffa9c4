"""Modified augmentation factor (MAF), W/kg (docs/calculator.md#formulas).

After Mooney, Rouse, Herr (2014) "Autonomous exoskeleton reduces metabolic cost of human walking
during load carriage", J NeuroEng Rehabil 11:80 (augmentation factor), with the inertia terms of
the reference study (Bonab et al. 2021):

    MAF = (p⁺ − p_dis)/η_m − Σ_i β_i m_i/M − Σ_j γ_j I_j/M
    p_dis = (1 − η)·(p⁻ − p⁺) if p⁺ < p⁻ else 0

η_m = 0.41 (muscle efficiency of positive work), β (foot, shank, thigh, waist) = 14.8, 5.6, 5.6,
3.3 W/kg (Mooney et al. 2014; the reference study's code uses 3.2 at the waist — setting
``maf_beta_waist_w_per_kg``), γ (foot, shank, thigh) = 47.22, 27.78, 125.07 W/(kg·m²); p⁺, p⁻
device figures (hip + knee, both legs, W/kg); m_i (kg) and I_j (kg·m², about the hip); M body
mass (kg).

Dissipation *lowers* the augmentation factor, as in Mooney et al. (2014) and in the reference
study's code (its paper's printed equation reads as if it were added). With regeneration of
efficiency η a fraction η of the dissipated surplus is recovered: p_dis(η) = (1 − η)·p_dis(0),
so the MAF never falls with η and a design that does not dissipate (p⁺ ≥ p⁻) is unchanged.
"""

from __future__ import annotations

import numpy as np

MUSCLE_EFFICIENCY = 0.41                   #: η_m (Mooney 2014)
BETA_W_PER_KG = {"foot": 14.8, "shank": 5.6, "thigh": 5.6, "waist": 3.3}   #: per kg carried
GAMMA_W_PER_KG_M2 = {"foot": 47.22, "shank": 27.78, "thigh": 125.07}       #: per kg·m²


def dissipated_power_w_per_kg(pos_w_per_kg, neg_w_per_kg, eta=0.0):
    """p_dis(η) = (1 − η)·(p⁻ − p⁺) where p⁺ < p⁻, else 0 [W/kg, or the inputs' unit]. NaN propagates."""
    pos = np.asarray(pos_w_per_kg, float)
    neg = np.asarray(neg_w_per_kg, float)
    surplus = neg - pos
    return np.where(np.isnan(surplus), np.nan, (1.0 - eta) * np.where(surplus > 0, surplus, 0.0))


def carrying_cost_w_per_kg(masses_kg, inertias_kg_m2, body_mass_kg, beta_w_per_kg=None,
                           gamma_w_per_kg_m2=None):
    """Carrying cost of the MAF, Σ β_i m_i/M + Σ γ_j I_j/M.

    Parameters
    ----------
    masses_kg : dict of str to array_like
        Segment ('foot', 'shank', 'thigh', 'waist') → device mass there, both sides [kg].
    inertias_kg_m2 : dict of str to array_like
        Segment ('foot', 'shank', 'thigh') → added inertia about the hip, both sides [kg·m²].
    body_mass_kg : array_like
        Body mass M of the trial [kg].
    beta_w_per_kg, gamma_w_per_kg_m2 : dict, optional
        Per-segment costs (default :data:`BETA_W_PER_KG`, :data:`GAMMA_W_PER_KG_M2`).

    Returns
    -------
    ndarray
        Carrying cost [W/kg].

    References
    ----------
    Mooney LM, Rouse EJ, Herr HM (2014) J NeuroEng Rehabil 11:80; the reference study's inertia
    terms (docs/calculator.md#formulas, "MAF").
    """
    beta = BETA_W_PER_KG if beta_w_per_kg is None else beta_w_per_kg
    gamma = GAMMA_W_PER_KG_M2 if gamma_w_per_kg_m2 is None else gamma_w_per_kg_m2
    cost = 0.0
    for seg, m in masses_kg.items():
        cost = cost + beta[seg] * np.asarray(m, float)
    for seg, i in inertias_kg_m2.items():
        cost = cost + gamma[seg] * np.asarray(i, float)
    return cost / np.asarray(body_mass_kg, float)


def maf_w_per_kg(pos_w_per_kg, neg_w_per_kg, carrying_cost, eta=0.0,
                 muscle_efficiency=MUSCLE_EFFICIENCY):
    """Modified augmentation factor, MAF = (p⁺ − p_dis(η))/η_m − carrying cost.

    Parameters
    ----------
    pos_w_per_kg, neg_w_per_kg : array_like
        Device mean positive power p⁺ and mean negative power p⁻ (a positive number), hip + knee,
        both legs [W/kg].
    carrying_cost : array_like
        :func:`carrying_cost_w_per_kg` [W/kg].
    eta : float
        Regeneration efficiency η [-]: p_dis scaled by (1 − η).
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
    return (pos - dissipated_power_w_per_kg(pos, neg_w_per_kg, eta)) / muscle_efficiency - carrying_cost
