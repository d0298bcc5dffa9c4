"""The inputs panel: every field of ``calculator.settings.Settings`` plus the grid source.

Each numeric field is an :class:`~textual.widgets.Input` with validators; a value that parses and
passes them is posted as :class:`app.messages.SettingEdited` (the app then runs
``Settings.validate()`` and may still refuse it through :meth:`InputsPanel.refuse`); text that does
not parse is posted as :class:`app.messages.InputRefused` and shown under the field, and the last
valid value keeps driving the results. Choice fields are :class:`~textual.widgets.Select`.

Units as typed: η in percent (0–65 %, stored as a fraction), everything else in the unit of the
``Settings`` field name (kg, m, N·m, kg·m²); transmission ratios accept ``auto`` (or an empty
field) for N = T_limit / T_m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from textual.app import ComposeResult
from textual.containers import VerticalScroll
from textual.validation import ValidationResult, Validator
from textual.widgets import Collapsible, Input, Label, Select, Static

from exopareto.app.messages import InputRefused, SettingEdited, SourceChosen

AUTO_WORDS = ("", "auto")


@dataclass(frozen=True)
class FieldSpec:
    """How one ``Settings`` field is shown and parsed."""

    name: str               # Settings field
    label: str              # shown label, with unit
    kind: str = "float"     # 'float' | 'ratio' (auto or > 0) | 'percent' (shown ×100)
    minimum: float = 0.0
    maximum: float | None = None
    strictly_positive: bool = False
    help: str = ""


def parse_field(spec: FieldSpec, text: str) -> object:
    """Parse the text of field ``spec`` into the ``Settings`` value; ValueError names the field."""
    t = text.strip().lower().replace(",", ".")
    if spec.kind == "ratio" and t in AUTO_WORDS:
        return None
    try:
        v = float(t)
    except ValueError:
        expect = "a number or 'auto'" if spec.kind == "ratio" else "a number"
        raise ValueError(f"{spec.label}: {text!r} is not {expect}") from None
    if not math.isfinite(v):
        raise ValueError(f"{spec.label}: {text!r} is not finite")
    if spec.strictly_positive and v <= 0:
        raise ValueError(f"{spec.label}: must be > 0 (got {v:g})")
    if v < spec.minimum:
        raise ValueError(f"{spec.label}: must be ≥ {spec.minimum:g} (got {v:g})")
    if spec.maximum is not None and v > spec.maximum:
        raise ValueError(f"{spec.label}: must be ≤ {spec.maximum:g} (got {v:g})")
    return v / 100.0 if spec.kind == "percent" else v


def format_field(spec: FieldSpec, value: object) -> str:
    """Text shown in the field for ``Settings`` value ``value``."""
    if value is None:
        return "auto"
    v = float(value) * (100.0 if spec.kind == "percent" else 1.0)
    return f"{v:.6g}"


class FieldValidator(Validator):
    """Textual validator running :func:`parse_field` (so the message names the field)."""

    def __init__(self, spec: FieldSpec) -> None:
        super().__init__()
        self.spec = spec

    def validate(self, value: str) -> ValidationResult:
        try:
            parse_field(self.spec, value)
        except ValueError as exc:
            return self.failure(str(exc))
        return self.success()


def _placement_fields(row: str, title: str) -> tuple[FieldSpec, ...]:
    return (
        FieldSpec(f"{row}_waist_mass_kg", f"{title}Waist mass kg"),
        FieldSpec(f"{row}_thigh_mass_kg", f"{title}Thigh mass kg"),
        FieldSpec(f"{row}_thigh_com_m", f"{title}Thigh CoM below hip m"),
        FieldSpec(f"{row}_shank_mass_kg", f"{title}Shank mass kg"),
        FieldSpec(f"{row}_shank_com_below_knee_m", f"{title}Shank CoM below knee m"),
    )


#: Main fields, in panel order (SPEC §5 inputs).
MAIN_FIELDS: tuple[FieldSpec, ...] = (
    FieldSpec("motor_peak_torque_nm", "Motor peak torque N·m", strictly_positive=True),
    FieldSpec("rotor_inertia_kg_m2", "Rotor inertia kg·m²"),
    FieldSpec("motor_mass_kg", "Extra motor mass kg/motor"),
    FieldSpec("transmission_ratio_hip", "Transmission N hip (auto)", kind="ratio",
              strictly_positive=True),
    FieldSpec("transmission_ratio_knee", "Transmission N knee (auto)", kind="ratio",
              strictly_positive=True),
    FieldSpec("regen_efficiency", "Regeneration η %", kind="percent", maximum=65.0),
    FieldSpec("thigh_length_m", "Thigh (leg) length m"),
    FieldSpec("unloaded_leg_inertia_kg_m2", "Unloaded leg inertia kg·m²", strictly_positive=True),
)
PLACEMENT_GROUPS: tuple[tuple[str, str, tuple[FieldSpec, ...]], ...] = (
    ("mono_knee", "Mono, unit at knee", _placement_fields("mono_knee", "")),
    ("mono_thigh", "Mono, unit on thigh", _placement_fields("mono_thigh", "")),
    ("mono_shank", "Mono, unit on shank", _placement_fields("mono_shank", "")),
    ("bi", "Bi-articular", _placement_fields("bi", "")),
)
ALL_FIELDS: dict[str, FieldSpec] = {f.name: f for f in MAIN_FIELDS}
for _row, _title, _fields in PLACEMENT_GROUPS:
    ALL_FIELDS.update({f.name: f for f in _fields})

CONDITION_OPTIONS = (("no load", "noload"), ("loaded (backpack)", "loaded"))
PLACEMENT_OPTIONS = (("knee unit at the knee", "mono_knee"), ("knee unit on the thigh", "mono_thigh"),
                     ("knee unit on the shank", "mono_shank"))
BROWNING_OPTIONS = (("anchored", "anchored"), ("verbatim", "verbatim"))
SELECT_FIELDS = ("condition", "placement", "browning_variant")


def input_id(field: str) -> str:
    return f"in-{field.replace('_', '-')}"


class InputsPanel(VerticalScroll):
    """Left-hand panel of inputs. Holds no settings of its own: the app owns them."""

    def __init__(self, settings, sources: list[str], source: str, **kwargs) -> None:
        super().__init__(**kwargs)
        self._settings = settings
        self._sources = list(sources)
        self._source = source
        self._quiet = False  # True while the app writes values in (no messages back)

    # ---- composition ------------------------------------------------------------------------
    def _field(self, spec: FieldSpec) -> ComposeResult:
        # label, field and error line sit directly in the panel (no wrapper container): one
        # message hop less between a keystroke and the recomputation
        yield Label(spec.label, classes="field-label")
        yield Input(value=format_field(spec, getattr(self._settings, spec.name)),
                    id=input_id(spec.name), validators=[FieldValidator(spec)],
                    validate_on=["changed", "submitted"], select_on_focus=True,
                    compact=True)
        yield Static("", classes="field-error", id=f"err-{spec.name.replace('_', '-')}")

    def compose(self) -> ComposeResult:
        yield Label("Condition", classes="field-label")
        yield Select(CONDITION_OPTIONS, value=self._settings.condition, allow_blank=False,
                     id="sel-condition", compact=True)
        yield Label("Grid source", classes="field-label")
        yield Select([(s, s) for s in self._sources], value=self._source, allow_blank=False,
                     id="sel-source", compact=True)
        for spec in MAIN_FIELDS:
            yield from self._field(spec)
        yield Label("Mono knee-unit placement", classes="field-label")
        yield Select(PLACEMENT_OPTIONS, value=self._settings.placement, allow_blank=False,
                     id="sel-placement", compact=True)
        yield Label("Browning inertia model", classes="field-label")
        yield Select(BROWNING_OPTIONS, value=self._settings.browning_variant, allow_blank=False,
                     id="sel-browning-variant", compact=True)
        for row, title, fields in PLACEMENT_GROUPS:
            with Collapsible(title=f"{title}, per side", collapsed=row != self._settings.placement,
                             id=f"group-{row.replace('_', '-')}"):
                for spec in fields:
                    yield from self._field(spec)

    # ---- app → panel ------------------------------------------------------------------------
    def show_settings(self, settings) -> None:
        """Write ``settings`` into the fields (e.g. after ``--set`` or a palette command)."""
        self._settings = settings
        self._quiet = True
        try:
            for name, spec in ALL_FIELDS.items():
                inp = self.query_one(f"#{input_id(name)}", Input)
                text = format_field(spec, getattr(settings, name))
                if inp.value != text:
                    inp.value = text
                self._show_error(name, "")
            for name in SELECT_FIELDS:
                sel = self.query_one(f"#sel-{name.replace('_', '-')}", Select)
                if sel.value != getattr(settings, name):
                    sel.value = getattr(settings, name)
        finally:
            self.call_after_refresh(self._unquiet)

    def _unquiet(self) -> None:
        self._quiet = False

    def accept(self, settings, field: str) -> None:
        """The app took the value of ``field``: clear its error."""
        self._settings = settings
        self._show_error(field, "")

    def refuse(self, field: str, reason: str) -> None:
        """Show why the value of ``field`` was refused (the last valid value stays in use)."""
        self._show_error(field, reason)

    def _show_error(self, field: str, reason: str) -> None:
        if field not in ALL_FIELDS:
            return
        err = self.query_one(f"#err-{field.replace('_', '-')}", Static)
        if str(err.content) == reason:
            return
        err.update(reason)
        err.set_class(bool(reason), "visible")
        self.query_one(f"#{input_id(field)}", Input).set_class(bool(reason), "-refused")

    # ---- events -----------------------------------------------------------------------------
    def on_input_changed(self, event: Input.Changed) -> None:
        event.stop()
        field = (event.input.id or "")[3:].replace("-", "_")
        spec = ALL_FIELDS.get(field)
        if spec is None or self._quiet:
            return
        if event.validation_result is not None and not event.validation_result.is_valid:
            reason = "; ".join(event.validation_result.failure_descriptions)
            self._show_error(field, reason)
            self.post_message(InputRefused(field, reason))
            return
        try:
            value = parse_field(spec, event.value)
        except ValueError as exc:  # validators off (should not happen): same message
            self._show_error(field, str(exc))
            self.post_message(InputRefused(field, str(exc)))
            return
        if value != getattr(self._settings, field):
            self.post_message(SettingEdited(field, value))
        else:
            self._show_error(field, "")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        event.stop()
        self.screen.focus_next()

    def on_select_changed(self, event: Select.Changed) -> None:
        event.stop()
        if self._quiet or event.value is Select.NULL:
            return
        sid = event.select.id or ""
        if sid == "sel-source":
            if event.value != self._source:
                self._source = str(event.value)
                self.post_message(SourceChosen(str(event.value)))
            return
        field = sid[4:].replace("-", "_")
        if field == "placement":
            for row, _title, _f in PLACEMENT_GROUPS:
                if row != "bi":
                    self.query_one(f"#group-{row.replace('_', '-')}", Collapsible).collapsed = row != event.value
        if event.value != getattr(self._settings, field):
            self.post_message(SettingEdited(field, event.value))

    def set_source(self, source: str) -> None:
        self._source = source
        sel = self.query_one("#sel-source", Select)
        if sel.value != source:
            self._quiet = True
            sel.value = source
            self.call_after_refresh(self._unquiet)
