"""The first screen at the default 180×52 explains itself (issue 22): both axis quantities of the
Pareto plot, both design labels whole, designs A and B visible without scrolling, every column
of the table on screen, the RMSE table's meaning, the legend's notes, "n = 1" instead of ±nan.
Real data: the one-trial store of tests/conftest.py (subject 05, trial 1); the legend and tick
helpers also on small frames/ranges made in the tests (synthetic, said where)."""

from __future__ import annotations

import math
import re

import polars as pl
import pytest

from exopareto.app import session
from exopareto.app.app import ExoParetoApp, MainScreen
from exopareto.app.widgets.config_table import header_text
from exopareto.app.widgets.pareto_plot import ParetoPlot
from exopareto.app.widgets.profile_plot import ProfilePlot
from exopareto.app.widgets.rmse_table import RmseTable
from exopareto.app.widgets.ticks import nice_ticks, tick_labels

FIRST_SCREEN = (180, 52)
ANSI = re.compile(r"\x1b\[[0-9;]*m")


def drawn(plot) -> str:
    return ANSI.sub("", plot.plt.build())


async def test_first_screen_at_180x52_real_data(small_real_db):
    app = ExoParetoApp(small_real_db)
    async with app.run_test(size=FIRST_SCREEN) as pilot:
        await pilot.pause()
        await pilot.pause()
        await app.workers.wait_for_complete()    # A's and B's profiles are read in a thread
        await pilot.pause()
        main = app.screen
        assert isinstance(main, MainScreen)
        a, b = main.view.design_a, main.view.design_b
        assert a is not None and b is not None and a != b
        pareto = main.query_one("#pareto", ParetoPlot)
        text = drawn(pareto)
        for slot, (device, label) in (("A", a), ("B", b)):          # whole labels, nothing drawn over them
            assert f"{slot} {device}:{label}" in text
        assert "R unp %: reduction vs device worn unpowered" in text    # y quantity
        assert "power with regeneration, W/kg" in text                 # x quantity
        # A and B are the first rows whatever the sort, and every column fits the table's width
        table = main.table
        assert table.fixed_rows == 2
        assert [table.coordinate_to_cell_key((i, 0)).row_key.value for i in (0, 1)] == ["pin:A", "pin:B"]
        assert table.virtual_size.width <= table.scrollable_content_region.width
        table.sort_by("power", descending=True)
        await pilot.pause()
        assert [table.coordinate_to_cell_key((i, 0)).row_key.value for i in (0, 1)] == ["pin:A", "pin:B"]
        # the RMSE table says what its numbers are
        rmse = main.query_one("#rmse", RmseTable)
        assert rmse.display and "RMSE between designs A and B" in str(rmse.border_title)
        # the profile plot: its quantity on the border, the phases named on the x axis
        plot = main.query_one("#profile", ProfilePlot)
        assert "(one leg, mean of trials)" in str(plot.border_subtitle)
        assert all(p in drawn(plot) for p in ("LR", "MSt", "TSt", "PSw", "ISw", "MSw", "TSw"))
        # one trial: no SD anywhere, the status line says n = 1 (not ±nan)
        status = str(main.query_one("#status").content)
        assert "nan" not in status and "n = 1" in status
        assert "±" not in str(table.get_cell("mono/Cb", "reduction"))
        legend = str(main.query_one("#legend").content)
        assert "ideal = unlimited torque" in legend and "n = 1 trial: no SD" in legend
        assert all(len(line) <= session.LEGEND_WIDTH + 20 for line in legend.splitlines())


def test_reading_notes_count_and_explain():
    """SYNTHETIC frame: 3 torque-limited rows and an ideal one per device."""
    frame = pl.DataFrame({
        "device": ["mono"] * 4 + ["bi"] * 4,
        "label": ["ideal", "Aa", "Ab", "Ac"] * 2,
        "reduction_pct_mean": [46.0, 45.0, 44.0, 43.0, 40.0, 39.0, 38.0, 37.0],
        "reduction_unpowered_pct_mean": [20.0, 19.0, 21.0, 20.5, 22.0, 21.0, 22.5, 23.0],
        "reduction_penalised_pct_mean": [-70.0, -60.0, 5.0, -10.0, -30.0, 2.0, -1.0, 3.0],
        "maf_w_per_kg": [-0.7, -0.5, 0.1, -0.2, -0.1, 0.2, 0.3, 0.4],
        "n_trials": [21] * 8,
    })
    notes = session.reading_notes(frame, {"A": ("mono", "Aa"), "B": ("bi", "Ac")})
    text = " · ".join(notes)
    assert notes[0].startswith("ideal = unlimited torque")
    assert "R net < 0 in 3/6" in text and "MAF < 0 in 2/6" in text      # ideal rows not counted
    assert "Red % favours A, R unp B" in text                             # 45 > 37 but 19 < 23
    # mono Ab (44, 21) vs Ac (43, 20.5): A better both ways, nothing to explain
    same = " · ".join(session.reading_notes(frame, {"A": ("mono", "Ab"), "B": ("mono", "Ac")}))
    assert "favours" not in same and "n = 1" not in same
    # mono Ac (43, 20.5) vs Ab (44, 21): B better both ways; Ab vs Aa (45, 19) swaps
    assert "favours" not in " · ".join(session.reading_notes(frame, {"A": ("mono", "Ac"), "B": ("mono", "Ab")}))
    assert "Red % favours B, R unp A" in " · ".join(session.reading_notes(frame, {"A": ("mono", "Ab"), "B": ("mono", "Aa")}))
    lines = session.legend_text(frame, {"A": ("mono", "Aa"), "B": ("bi", "Ac")}).splitlines()
    assert lines[0].startswith("baseline of each reduction") and len(lines) <= 4
    assert all(len(line) <= session.LEGEND_WIDTH or " · " not in line for line in lines)


@pytest.mark.parametrize("lo, hi", [(-52.2, 61.5), (19.35, 23.39), (1.407, 1.740), (0.0, 2.8), (-0.004, 0.003)])
def test_nice_ticks_are_even_round_and_inside(lo, hi):
    ticks, labels = tick_labels(nice_ticks(lo, hi, 5))
    steps = {round(b - a, 12) for a, b in zip(ticks, ticks[1:])}
    assert len(steps) == 1 and 3 <= len(ticks) <= 11
    step = steps.pop()
    mantissa = step / 10 ** math.floor(math.log10(step))
    assert min(abs(mantissa - m) for m in (1, 2, 5)) < 1e-9
    assert lo - 1e-12 <= ticks[0] and ticks[-1] <= hi + 1e-12
    assert len(set(labels)) == len(labels)                       # enough decimals to tell them apart
    assert all(float(t) == pytest.approx(v, abs=step / 100) for t, v in zip(labels, ticks))


def test_header_text_puts_the_unit_under_the_name():
    assert header_text("P regen W/kg") == "P regen\nW/kg"
    assert header_text("Red %") == "Red\n%"
    assert header_text("Device") == "Device"
