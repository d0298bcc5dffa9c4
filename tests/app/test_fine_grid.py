"""Fine grids in the app (issue 21 item 1): the table's window and order, the Pareto plot's thinning.

The pure functions run on SYNTHETIC frames made here (said per test); the app runs on a REAL
fine grid: `solver build-db --limits 30:70:5` on trial 05/1 (164 configurations per condition,
more than one page of the table). Speed is measured by benchmarks/app_latency.py, not here.
"""

from __future__ import annotations

import numpy as np
import polars as pl
import pytest

from exopareto.app import table_order
from exopareto.app.table_order import (NEIGHBOUR_STEPS, PAGE_ROWS, display_order, filter_mask, focus_order,
                                       neighbour_distance)
from exopareto.app.widgets.pareto_plot import thinned


def synthetic_frame(step: float = 2.0) -> pl.DataFrame:
    """SYNTHETIC: a result-like frame of a fine grid: per device an ideal row and every hip × knee
    limit pair of 30…70 N·m in ``step``; made-up power and reduction (reduction rises with both
    limits, power too), a few rows marked as fronts."""
    rows = []
    for device in ("mono", "bi"):
        rows.append(dict(device=device, label="ideal", hip_limit_nm=None, knee_limit_nm=None))
        for h in np.arange(70, 29, -step):
            for k in np.arange(70, 29, -step):
                rows.append(dict(device=device, label=f"H{h:g}K{k:g}", hip_limit_nm=float(h), knee_limit_nm=float(k)))
    f = pl.DataFrame(rows, schema={"device": pl.Utf8, "label": pl.Utf8, "hip_limit_nm": pl.Float64,
                                    "knee_limit_nm": pl.Float64})
    h, k = f["hip_limit_nm"].fill_null(90.0).to_numpy(), f["knee_limit_nm"].fill_null(90.0).to_numpy()
    power = 0.01 * h + 0.02 * k
    front = (f["label"] != "ideal").to_numpy() & (k == 30.0)
    return f.with_columns(pl.Series("power_regen_w_per_kg_mean", power), pl.Series("front", front),
                          pl.Series("front_all", front & (f["device"] == "bi").to_numpy()))


def test_focus_order_fronts_then_neighbourhoods_then_ideal_then_rest():
    """SYNTHETIC frame (1,764 rows): the order puts every front row first (each device's by
    power), then the 5 × 5 neighbourhoods of A and B nearest first, the ideal rows, the rest in
    the frame's order; it is a permutation."""
    f = synthetic_frame(step=1.0)
    designs = {"A": ("mono", "H50K50"), "B": ("bi", "H31K31")}
    order = focus_order(f, designs)
    assert sorted(order.tolist()) == list(range(f.height))
    shown = f[order]
    n_front = int(f["front"].sum())
    head = shown.head(n_front)
    assert head["front"].all()
    for device in ("mono", "bi"):
        p = head.filter(pl.col("device") == device)["power_regen_w_per_kg_mean"].to_list()
        assert p == sorted(p)
    dist = neighbour_distance(f, designs)
    near = np.isfinite(dist) & ~f["front"].to_numpy()
    n_near = int(near.sum())
    # A in the middle of the grid: the whole 5 × 5 block; B one step from the corner: 4 × 4, less
    # its front row (knee 30 N·m is the front here)
    block = 2 * NEIGHBOUR_STEPS + 1
    assert n_near == block * block + (4 * 4 - 4)
    mid = shown.slice(n_front, n_near)
    d_mid = neighbour_distance(mid, designs)
    assert np.all(np.isfinite(d_mid)) and np.all(np.diff(d_mid[mid["device"].to_numpy() == "mono"]) >= 0)
    assert shown.slice(n_front + n_near, 2)["label"].to_list() == ["ideal", "ideal"]
    rest = order[n_front + n_near + 2:]
    assert np.all(np.diff(rest) > 0)      # the frame's order


def test_neighbourhood_is_within_grid_steps_of_the_design_and_same_device():
    """SYNTHETIC frame: a row is in A's neighbourhood iff same device and both limits within
    NEIGHBOUR_STEPS steps (2 N·m on a 1 N·m grid, 20 N·m on a 10 N·m grid)."""
    for step in (1.0, 10.0):
        f = synthetic_frame(step=step)
        d = neighbour_distance(f, {"A": ("bi", "H50K50"), "B": None})
        hip, knee = f["hip_limit_nm"].to_numpy(), f["knee_limit_nm"].to_numpy()
        want = ((f["device"] == "bi").to_numpy() & (np.abs(hip - 50) <= NEIGHBOUR_STEPS * step + 1e-9)
                & (np.abs(knee - 50) <= NEIGHBOUR_STEPS * step + 1e-9))
        assert np.array_equal(np.isfinite(d), want), step
        i = f["label"].to_list().index("H50K50", f.height // 2)
        assert d[i] == 0.0


def test_display_order_sort_filter_and_small_grids():
    """SYNTHETIC frames: a sort orders every row (nulls last); a filter keeps only its rows; a
    grid of at most one page keeps the frame's order."""
    f = synthetic_frame(step=1.0)
    designs = {"A": ("mono", "H50K50"), "B": ("bi", "H40K60")}
    s = display_order(f, "power_regen_w_per_kg_mean", True, "all", designs)
    p = s["power_regen_w_per_kg_mean"].to_list()
    assert s.height == f.height and p == sorted(p, reverse=True)
    fronts = display_order(f, None, False, "fronts", designs)
    assert fronts.height == int(f["front"].sum()) and fronts["front"].all()
    near = display_order(f, None, False, "near", designs)
    assert near.height == 2 * 25
    assert set(display_order(f, None, False, "bi", designs)["device"]) == {"bi"}
    small = synthetic_frame(step=10.0)           # 2 × 26 rows ≤ one page
    assert small.height <= PAGE_ROWS
    assert display_order(small, None, False, "all", designs).equals(small)
    with pytest.raises(ValueError, match="filter"):
        filter_mask(f, "nope", designs)
    assert table_order.next_filter(table_order.FILTER_ORDER[-1]) == "all"


def test_thinned_keeps_one_point_per_subcell_and_only_real_points():
    """SYNTHETIC points: 20,000 in a small band thin to at most one per sub-cell, every kept point
    is one of the input points, every occupied sub-cell keeps one, the order is kept."""
    rng = np.random.default_rng(1)
    x = rng.uniform(0.5, 1.5, 20_000)
    y = 10 + 5 * x + rng.normal(0, 0.2, x.size)
    cells, sub = (60, 16), (2, 4)
    xlim, ylim = (0.0, 2.0), (8.0, 20.0)
    tx, ty = thinned(x, y, xlim, ylim, cells, sub)
    nx, ny = cells[0] * sub[0], cells[1] * sub[1]

    def cell_of(a, b):
        return (np.clip(((np.asarray(a) - xlim[0]) / 2.0 * nx).astype(int), 0, nx - 1) * ny
                + np.clip(((np.asarray(b) - ylim[0]) / 12.0 * ny).astype(int), 0, ny - 1))
    kept = cell_of(tx, ty)
    assert len(set(kept.tolist())) == len(kept)                    # one per sub-cell
    assert set(kept.tolist()) == set(cell_of(x, y).tolist())       # every occupied sub-cell
    assert len(tx) < 2_000
    pairs = set(zip(x.tolist(), y.tolist()))
    assert all((a, b) in pairs for a, b in zip(tx, ty))
    idx = [int(np.flatnonzero(x == a)[0]) for a in tx]
    assert idx == sorted(idx)
    assert thinned([1.0], [2.0], xlim, ylim, cells) == ([1.0], [2.0])
