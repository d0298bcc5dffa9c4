"""Gait phases per trial (docs/calculator.md#gait-phases): Perry's seven phases scaled to the trial's toe-off.

Perry J, Burnfield JM (2010) "Gait Analysis: Normal and Pathological Function", 2nd ed., ch. 2:
with toe-off at 62 % of the cycle the phases are (% gait cycle, 0 = heel strike)

    loading response 0–10, mid-stance 10–30, terminal stance 30–50, pre-swing 50–62,
    initial swing 62–75, mid-swing 75–87, terminal swing 87–100.

For a trial with toe-off at T %, stance boundaries are scaled by T/62 and swing boundaries by
(100 − T)/38 from toe-off: b' = b·T/62 for b ≤ 62, b' = T + (b − 62)·(100 − T)/38 for b ≥ 62.
A frame at gait % g belongs to the phase with start ≤ g < end (the last phase also takes g = 100).

The definition itself lives in :mod:`exopareto.datasets.phases` (the lowest layer, so the solver
uses the same one); this module re-exports it and adds :func:`phase_table`.
"""

from __future__ import annotations

from exopareto.datasets.phases import (PERRY_BOUNDARIES_PCT, PERRY_TOE_OFF_PCT, PHASES, phase_boundaries_pct,
                                      phase_index)

__all__ = ["PERRY_BOUNDARIES_PCT", "PERRY_TOE_OFF_PCT", "PHASES", "phase_boundaries_pct", "phase_index",
           "phase_table"]


def phase_table(toe_off_pct: float) -> list[tuple[str, float, float]]:
    """[(phase, start %, end %), …] for one trial."""
    b = phase_boundaries_pct(toe_off_pct)
    return [(p, float(b[i]), float(b[i + 1])) for i, p in enumerate(PHASES)]
