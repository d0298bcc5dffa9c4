"""Benchmark: recompute time of the calculator for one settings change (docs/calculator.md#benchmark: < 50 ms).

Imports the reference grid (bonab2021 reference/grid.csv, read where it lies) into a temporary
store, loads it once, then times ``calculator.chain.evaluate`` (``DesignChain.run_model`` + frame) over N random settings changes
(condition, η, motor torque and inertia, motor mass, placement, fixed/auto ratios, thigh length)
and prints p50/p95/max in ms.

    python benchmarks/calculator.py [--n 200] [--data DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import sys

import numpy as np

# this file is named like the package it benchmarks: keep its own folder off the import path
_here = str(Path(__file__).resolve().parent)
sys.path[:] = [p for p in sys.path if str(Path(p or ".").resolve()) != _here]


def random_settings(rng: np.random.Generator):
    from exopareto.calculator.settings import MAX_REGEN_EFFICIENCY, MONO_PLACEMENTS, Settings

    fixed = rng.random() < 0.3
    return Settings(
        condition=str(rng.choice(["noload", "loaded"])),
        regen_efficiency=float(rng.uniform(0.0, MAX_REGEN_EFFICIENCY)),
        motor_peak_torque_nm=float(rng.uniform(0.5, 5.0)),
        rotor_inertia_kg_m2=float(rng.uniform(1e-5, 1e-3)),
        motor_mass_kg=float(rng.uniform(0.0, 1.0)),
        placement=str(rng.choice(MONO_PLACEMENTS)),
        transmission_ratio_hip=float(rng.uniform(5, 50)) if fixed else None,
        transmission_ratio_knee=float(rng.uniform(5, 50)) if fixed else None,
        thigh_length_m=float(rng.uniform(0.35, 0.48)),
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--data", default=None)
    args = ap.parse_args(argv)
    from exopareto.calculator.chain import evaluate
    from exopareto.calculator.grid import load_grid
    from exopareto.solver.reference_import import import_reference

    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "bench.duckdb"
        t0 = time.perf_counter()
        import_reference(args.data, db, cross_check=False)
        t1 = time.perf_counter()
        grid = load_grid(db, "reference")
        t2 = time.perf_counter()
    rng = np.random.default_rng(12345)
    settings = [random_settings(rng) for _ in range(args.n)]
    evaluate(grid, settings[0])  # warm-up
    times = []
    for s in settings:
        t = time.perf_counter()
        df = evaluate(grid, s)
        times.append((time.perf_counter() - t) * 1000.0)
    t = np.asarray(times)
    print(f"store import {1000 * (t1 - t0):.0f} ms, load_grid {1000 * (t2 - t1):.0f} ms; "
          f"grid: {df.height} configurations × up to 21 trials per condition")
    print(f"evaluate over {args.n} random settings changes: p50 {np.percentile(t, 50):.2f} ms, "
          f"p95 {np.percentile(t, 95):.2f} ms, max {t.max():.2f} ms (target 16 ms, limit 50 ms)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
