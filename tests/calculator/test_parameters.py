"""The calculator's parameter table is the only place a setting's default or bound is written:
``Settings``, the app's input fields, the ``solver report`` flags and ``--set`` parsing are all
derived from it (no data involved; the values checked are the table's own)."""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import pytest

from exopareto.calculator.parameters import (PARAMETERS, PRESETS, Parameter, markdown_table,
                                             parse_settings_text, preset_defaults)
from exopareto.calculator.settings import MAX_REGEN_EFFICIENCY, Settings

REPO = Path(__file__).resolve().parents[2]


def numeric_rows():
    return [p for p in PARAMETERS.values() if p.kind != "choice"]


# ---------------------------------------------------------------- one row per field
def test_every_settings_field_has_exactly_one_row_in_table_order():
    fields = [f.name for f in dataclasses.fields(Settings)]
    assert fields == list(PARAMETERS)              # same names, same order, no extra row
    assert len(set(fields)) == len(fields)
    s = Settings()
    for f in dataclasses.fields(Settings):
        assert getattr(s, f.name) == PARAMETERS[f.name].default, f.name
    assert all(isinstance(p, Parameter) and p.name == n for n, p in PARAMETERS.items())


def test_rows_are_complete_and_defaults_valid():
    for p in PARAMETERS.values():
        assert p.label and p.help and p.source, p.name
        assert p.check(p.default) == p.default, p.name   # every default inside its own bounds
        if p.kind == "choice":
            assert p.default in p.choices and len(p.choice_labels) == len(p.choices), p.name
        if p.minimum is not None and p.maximum is not None:
            assert p.minimum < p.maximum, p.name
    assert MAX_REGEN_EFFICIENCY == PARAMETERS["regen_efficiency"].maximum
    assert Settings.__doc__.count("\n    ") >= len(PARAMETERS)   # generated docstring lists all


# ---------------------------------------------------------------- bound violations name the field
@pytest.mark.parametrize("name", [p.name for p in numeric_rows()])
def test_bound_violation_names_the_field(name):
    p = PARAMETERS[name]
    bad = []
    if p.minimum is not None:
        bad.append(p.minimum if p.exclusive_minimum else p.minimum - 1e-9)
    if p.maximum is not None:
        bad.append(p.maximum + 1e-9)
    bad += [math.nan, math.inf]
    for value in bad:
        with pytest.raises(ValueError, match=rf"^{name}: "):
            Settings().replace(**{name: value})
        with pytest.raises(ValueError, match=rf"^{name}: "):
            parse_settings_text({name: repr(value)})
    with pytest.raises(ValueError, match=rf"^{name}: "):
        Settings().replace(**{name: "1.0"})          # a string is not a number
    # the bounds themselves are accepted (inclusive) and round-trip through the text parser
    for edge in (p.minimum, p.maximum):
        if edge is not None and not (edge == p.minimum and p.exclusive_minimum):
            assert Settings().replace(**{name: edge}).__getattribute__(name) == edge
            assert p.parse(p.format(edge, display=True), display=True) == pytest.approx(edge)


@pytest.mark.parametrize("name", [n for n, p in PARAMETERS.items() if p.kind == "choice"])
def test_choice_violation_names_the_field(name):
    with pytest.raises(ValueError, match=rf"^{name}: "):
        Settings().replace(**{name: "no-such-choice"})
    for choice in PARAMETERS[name].choices:
        assert getattr(Settings().replace(**{name: choice}), name) == choice


def test_display_units_and_auto():
    eta = PARAMETERS["regen_efficiency"]
    assert eta.parse("50", display=True) == pytest.approx(0.5)
    assert eta.parse("0.5") == pytest.approx(0.5)
    assert eta.format(0.5) == "50"
    with pytest.raises(ValueError, match="Regeneration"):
        eta.parse("70", display=True)             # app: message starts with the field's label
    with pytest.raises(ValueError, match="^regen_efficiency"):
        eta.parse("0.7")                          # --set / CLI: with the field's name
    ratio = PARAMETERS["transmission_ratio_hip"]
    assert ratio.parse("auto") is None and ratio.parse("") is None and ratio.parse("25") == 25.0
    assert ratio.format(None) == "auto"
    assert PARAMETERS["motor_mass_kg"].parse("0,5") == 0.5   # decimal comma


def test_presets_overlay_the_table():
    assert preset_defaults("default") == {n: p.default for n, p in PARAMETERS.items()}
    assert Settings.from_preset("default") == Settings()
    assert Settings.from_preset(regen_efficiency=0.3).regen_efficiency == 0.3
    with pytest.raises(ValueError, match="preset"):
        preset_defaults("no-such-preset")
    for name, values in PRESETS.items():              # every preset only names table fields
        assert set(values) <= set(PARAMETERS), name


# ---------------------------------------------------------------- the derived interfaces
def test_app_fields_are_the_table_rows():
    from exopareto.app.widgets.inputs_panel import ALL_FIELDS, SELECT_FIELDS, select_options

    assert set(ALL_FIELDS) | set(SELECT_FIELDS) == set(PARAMETERS)
    assert not set(ALL_FIELDS) & set(SELECT_FIELDS)
    for name, spec in ALL_FIELDS.items():
        assert spec is PARAMETERS[name]
    for name in SELECT_FIELDS:
        assert [v for _t, v in select_options(name)] == list(PARAMETERS[name].choices)


def test_set_parsing_covers_every_row():
    from exopareto.app.overrides import apply_overrides

    texts = {n: p.format(p.default, display=False) for n, p in PARAMETERS.items()}
    settings, _view = apply_overrides(Settings(), texts)
    assert settings == Settings()
    def other(p):
        if p.kind == "choice":
            return p.choices[-1]
        return p.maximum if p.maximum is not None else 0.5
    expected = {n: other(p) for n, p in PARAMETERS.items()}
    settings, _view = apply_overrides(Settings(), {n: PARAMETERS[n].format(v, display=False)
                                                   for n, v in expected.items()})
    for n, v in expected.items():
        assert getattr(settings, n) == pytest.approx(v) if isinstance(v, float) else getattr(settings, n) == v, n


def test_report_flags_are_generated_from_the_table(capsys):
    import argparse

    from exopareto.cli.report import REPORT_OWN, add_report_arguments, flag_dest, settings_from_args

    parser = argparse.ArgumentParser(prog="report")
    add_report_arguments(parser)
    flags = {a.option_strings[0]: a for a in parser._actions if a.option_strings}
    for p in PARAMETERS.values():
        if p.cli_flag and p.name not in REPORT_OWN:
            assert p.cli_flag in flags and flags[p.cli_flag].dest == flag_dest(p), p.name
    assert flags["--eta"].default == PARAMETERS["regen_efficiency"].maximum
    args = parser.parse_args(["--motor-torque", "3", "--ratio-hip", "auto", "--set", "bi_waist_mass_kg=5",
                              "--browning", "verbatim"])
    s = settings_from_args(args, "loaded")
    assert (s.motor_peak_torque_nm, s.transmission_ratio_hip, s.bi_waist_mass_kg,
            s.browning_variant, s.condition) == (3.0, None, 5.0, "verbatim", "loaded")
    for argv, name in ((["--motor-torque", "0"], "motor_peak_torque_nm"),
                       (["--set", "thigh_length_m=-1"], "thigh_length_m"),
                       (["--set", "no_such=1"], "no_such")):
        with pytest.raises(SystemExit):
            parser.parse_args(argv)
        assert name in capsys.readouterr().err


def test_docs_settings_table_is_the_generated_one():
    text = (REPO / "docs" / "calculator.md").read_text(encoding="utf-8")
    assert markdown_table() in text, "regenerate with: python -m exopareto.calculator.parameters"


# ---------------------------------------------------------------- nothing written twice
#: Defaults and bounds distinctive enough to find as literals in code.
DISTINCTIVE = {PARAMETERS["rotor_inertia_kg_m2"].default, PARAMETERS["regen_efficiency"].maximum,
               PARAMETERS["unloaded_leg_inertia_kg_m2"].default}


def test_distinctive_defaults_and_bounds_are_written_only_in_the_table():
    """A numeric literal equal to the rotor inertia default, η's upper bound or I_leg's default
    in any non-test module other than the parameter table is a second definition."""
    hits = []
    for folder in ("calculator", "app", "cli", "benchmarks", "scripts", "solver", "store", "datasets"):
        for path in (REPO / folder).rglob("*.py"):
            if path.name == "parameters.py" and folder == "calculator":
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"))
            for node in ast.walk(tree):
                if isinstance(node, ast.Constant) and isinstance(node.value, float) and node.value in DISTINCTIVE:
                    hits.append(f"{path.relative_to(REPO)}:{node.lineno} {node.value}")
    assert not hits, hits
