"""Gait phases of a trial: Perry's seven phases scaled to the trial's own toe-off.

The one definition of the phases, used by the solver (joint-reaction peaks) and re-exported by
:mod:`exopareto.calculator.phases` for the calculator and the app: Perry J, Burnfield JM (2010) "Gait Analysis: Normal and Pathological Function", 2nd
ed., ch. 2 — with toe-off at 62 % of the cycle, loading response 0–10, mid-stance 10–30, terminal
stance 30–50, pre-swing 50–62, initial swing 62–75, mid-swing 75–87, terminal swing 87–100 (%
gait cycle). For toe-off at T %, stance boundaries scale by T/62 and swing boundaries by
(100 − T)/38 from toe-off. A frame at gait % g belongs to the phase with start ≤ g < end.
"""

from __future__ import annotations

import numpy as np

PHASES = ("loading_response", "mid_stance", "terminal_stance", "pre_swing",
          "initial_swing", "mid_swing", "terminal_swing")
PERRY_BOUNDARIES_PCT = (0.0, 10.0, 30.0, 50.0, 62.0, 75.0, 87.0, 100.0)
PERRY_TOE_OFF_PCT = 62.0


def phase_boundaries_pct(toe_off_pct: float) -> np.ndarray:
    """The eight phase boundaries (% gait cycle) for a trial with toe-off at ``toe_off_pct``."""
    t = float(toe_off_pct)
    if not (0.0 < t < 100.0):
        raise ValueError(f"toe_off_pct: {toe_off_pct!r} must be within (0, 100) %")
    b = np.asarray(PERRY_BOUNDARIES_PCT)
    return np.where(b <= PERRY_TOE_OFF_PCT, b * t / PERRY_TOE_OFF_PCT,
                    t + (b - PERRY_TOE_OFF_PCT) * (100.0 - t) / (100.0 - PERRY_TOE_OFF_PCT))


def phase_index(gait_pct, toe_off_pct: float) -> np.ndarray:
    """Phase index 0–6 of each gait % (see module docstring)."""
    b = phase_boundaries_pct(toe_off_pct)
    idx = np.searchsorted(b, np.asarray(gait_pct, float), side="right") - 1
    return np.clip(idx, 0, len(PHASES) - 1)
