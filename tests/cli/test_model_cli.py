"""``solver model info``: JSON contract and table output."""

from __future__ import annotations

import json

from exopareto.cli import main
from exopareto.solver.model import DEFAULT_VARIANT, get_model


def test_model_info_json(capsys):
    assert main(["model", "info", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    model = get_model(DEFAULT_VARIANT)                 # `model info` describes the default variant
    assert out["model"] == DEFAULT_VARIANT
    assert out["dofs"] == list(model.dofs) and out["dofs"][:2] == ["hip_flexion", "knee_angle"]
    assert out["muscles"] == list(model.muscles)
    assert set(out["moment_arms_m"]) == set(model.muscles)
    assert out["moment_arms_m"]["vasint"]["knee"] < 0 < out["moment_arms_m"]["iliacus"]["hip"]
    assert out["moment_arms_m"]["bflh"]["hip"] < 0 < out["moment_arms_m"]["bflh"]["knee"]
    assert out["max_isometric_force_n"]["vaslat"] > 1000
    assert 0.02 < out["optimal_fiber_length_m"]["iliacus"] < 0.5
    assert out["mujoco_version"] and out["myo_sim_version"]


def test_model_info_gas_variant_and_table(capsys):
    assert main(["model", "info", "--json", "--variant", "sagittal_hk_gas"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {"gaslat", "gasmed"} <= set(out["muscles"])
    assert out["moment_arms_m"]["gasmed"]["knee"] > 0
    assert main(["model", "info"]) == 0
    table = capsys.readouterr().out
    assert "vasint" in table and "r_knee [cm]" in table and "-0.00" not in table
