"""Configuration grid labels and parsing."""

import pytest

from exopareto.solver.grid import (configuration, device_configurations, label_for, limits_for_label, parse_limits,
                         standard_grid)


def test_standard_grid_has_53_configurations_in_reference_order():
    g = standard_grid()
    assert len(g) == 53
    assert g[0].device == "none"
    mono = [c for c in g if c.device == "mono"]
    assert mono[0].label == "ideal" and mono[1].label == "Aa" and mono[2].label == "Ab" and mono[-1].label == "Ee"
    assert (mono[1].hip_limit_nm, mono[1].knee_limit_nm) == (70, 70)


def test_labels_round_trip():
    assert label_for(50, 60) == "Cb"
    assert limits_for_label("Cb") == (50, 60)
    assert label_for(52, 38) == "H52K38"
    assert limits_for_label("H52K38") == (52, 38)


def test_parse_limits_and_finer_grid():
    assert parse_limits("30:70:2")[:3] == [70, 68, 66] and len(parse_limits("30:70:2")) == 21
    assert parse_limits("35,45") == [45, 35]
    assert len(standard_grid(parse_limits("30:70:2"))) == 1 + 2 * (1 + 21 * 21)
    for bad in ("70:30:2", "a,b", "0,10", "30:70:0"):
        with pytest.raises(ValueError, match="limits"):
            parse_limits(bad)


def test_cli_configuration_values():
    assert configuration("mono", "50", "60").label == "Cb"
    assert configuration("bi", "ideal", "ideal").label == "ideal"
    assert configuration("none").label == "unassisted"
    with pytest.raises(ValueError, match="hip"):
        configuration("mono", "-5", "60")
    with pytest.raises(ValueError, match="both"):
        configuration("mono", "50", "ideal")
    assert len(device_configurations("bi")) == 26
