"""User inputs of the design calculator as one frozen dataclass, generated from the parameter table.

:class:`Settings` has one field per row of :data:`exopareto.calculator.parameters.PARAMETERS`
(same name, unit in the name, the row's default); :meth:`Settings.validate` checks every field
with its row (:meth:`~exopareto.calculator.parameters.Parameter.check`), so a default or a bound is
written only in the table. The meaning and source of every field: docs/calculator.md
("Settings", generated from the same table).

Placement rows (masses per side, both sides count in the formulas; CoM distances of the thigh unit
below the hip and of the shank unit below the knee, the latter + ``thigh_length_m`` from the hip):
the bi-articular device always uses row ``bi``; ``placement`` chooses the mono-articular device's
row (docs/calculator.md, "Placement").
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from .parameters import MONO_PLACEMENTS, PARAMETERS, PLACEMENTS, preset_defaults

CONDITIONS = PARAMETERS["condition"].choices
BROWNING_VARIANTS = PARAMETERS["browning_variant"].choices
#: Upper bound of η (fraction), from the parameter table.
MAX_REGEN_EFFICIENCY = PARAMETERS["regen_efficiency"].maximum

__all__ = ["BROWNING_VARIANTS", "CONDITIONS", "DEFAULT_SETTINGS", "MAX_REGEN_EFFICIENCY",
           "MONO_PLACEMENTS", "MOTOR_SEGMENTS", "PLACEMENTS", "Placement", "Settings"]

#: Segment that carries each motor unit, per placement (for ``motor_mass_kg``).
MOTOR_SEGMENTS = {
    "bi": {"hip": "waist", "knee": "waist"},
    "mono_knee": {"hip": "waist", "knee": "thigh"},
    "mono_thigh": {"hip": "waist", "knee": "thigh"},
    "mono_shank": {"hip": "waist", "knee": "shank"},
}


@dataclass(frozen=True)
class Placement:
    """Masses [kg, per side] and CoM distances [m] of one placement's units."""

    waist_mass_kg: float
    thigh_mass_kg: float
    thigh_com_m: float            #: thigh unit CoM, distance below the hip joint [m]
    shank_mass_kg: float
    shank_com_below_knee_m: float  #: shank unit CoM, distance below the knee joint [m]


class _SettingsMethods:
    """Methods of :class:`Settings` (the fields come from the parameter table)."""

    @classmethod
    def from_preset(cls, preset: str = "default", **changes) -> "Settings":
        """Settings with the defaults of ``preset`` (:data:`~exopareto.calculator.parameters.PRESETS`),
        then ``changes`` applied; validated."""
        values = preset_defaults(preset)
        values.update(changes)
        return cls(**values).validate()

    def replace(self, **changes) -> "Settings":
        """A copy with ``changes`` applied (validated)."""
        new = dataclasses.replace(self, **changes)
        new.validate()
        return new

    def placement_for(self, device: str) -> str:
        """Placement row used for ``device``: 'bi' for bi, ``self.placement`` for mono."""
        return "bi" if device == "bi" else self.placement

    def placement_masses(self, placement: str) -> Placement:
        """The :class:`Placement` (per side) of row ``placement``, without extra motor mass."""
        if placement not in PLACEMENTS:
            raise ValueError(f"placement: {placement!r} is not one of {PLACEMENTS}")
        g = lambda name: getattr(self, f"{placement}_{name}")  # noqa: E731
        return Placement(g("waist_mass_kg"), g("thigh_mass_kg"), g("thigh_com_m"),
                         g("shank_mass_kg"), g("shank_com_below_knee_m"))

    def device_masses(self, device: str) -> Placement:
        """Per-side unit masses [kg] of ``device`` including ``motor_mass_kg`` on each motor's
        segment (:data:`MOTOR_SEGMENTS`); the CoM is not moved."""
        placement = self.placement_for(device)
        p = self.placement_masses(placement)
        extra = {"waist": 0.0, "thigh": 0.0, "shank": 0.0}
        for segment in MOTOR_SEGMENTS[placement].values():
            extra[segment] += self.motor_mass_kg
        return Placement(p.waist_mass_kg + extra["waist"], p.thigh_mass_kg + extra["thigh"],
                         p.thigh_com_m, p.shank_mass_kg + extra["shank"], p.shank_com_below_knee_m)

    def validate(self) -> "Settings":
        """Raise ``ValueError`` naming the first bad field; return self when all are valid."""
        for name, param in PARAMETERS.items():
            param.check(getattr(self, name))
        return self


def _field_type(kind: str) -> type:
    return {"choice": str, "float": float, "auto_float": "float | None"}[kind]  # type: ignore[return-value]


def _docstring() -> str:
    lines = ["All inputs of the calculator (:class:`exopareto.calculator.chain.DesignChain`), one field",
             "per row of the parameter table.", "", "Parameters", "----------"]
    for p in PARAMETERS.values():
        kind = {"choice": "str", "float": "float", "auto_float": "float or None"}[p.kind]
        lines += [f"{p.name} : {kind}",
                  f"    {p.describe()}"]
    return "\n".join(lines)


Settings = dataclasses.make_dataclass(
    "Settings",
    [(p.name, _field_type(p.kind), dataclasses.field(default=p.default)) for p in PARAMETERS.values()],
    bases=(_SettingsMethods,), frozen=True)
Settings.__module__ = __name__
Settings.__doc__ = _docstring()

DEFAULT_SETTINGS = Settings()
