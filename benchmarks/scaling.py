"""Benchmark: how `solver build-db` scales with the grid (run on demand, not in the test suite).

    python benchmarks/scaling.py                       # 2,226 / 6,930 / 14,322 simulations
    python benchmarks/scaling.py --limits "" 30:70:5 30:70:2      # any sizes ("" = the default grid)
    python benchmarks/scaling.py --limits "" 30:70:5 --add-json full.log   # + a grid.py --json run made apart

Runs benchmarks/grid.py once per grid size, each in a fresh process (so each peak memory is its
own), and fits by least squares, over the sizes,

    wall time  = a + b · simulations      → b in s per simulation
    peak RSS   = c + d · simulations      → d in MiB per simulation (flat memory: d ≈ 0)

(peak RSS = main + workers, as grid.py prints it), then extrapolates both to the 37,170-simulation
`--limits 30:70:2` grid. Before the streaming build the memory slope was 0.44 MiB per simulation.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

GRID = Path(__file__).with_name("grid.py")
#: Default sizes: the default grid, --limits 30:70:5 (165 configurations per trial) and
#: --limits 30:70:4 (341 per trial, the 14,322 grid of issue 11).
DEFAULT_LIMITS = ("", "30:70:5", "30:70:4")
FULL_GRID_SIMULATIONS = 37_170


def fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(intercept, slope, RMS residual) of the least-squares line y = a + b·x."""
    A = np.stack([np.ones_like(x), x], axis=1)
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    resid = y - A @ coef
    return float(coef[0]), float(coef[1]), float(np.sqrt(np.mean(resid ** 2)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--limits", nargs="+", default=list(DEFAULT_LIMITS),
                    help="one `--limits` value per grid size ('' = the default grid; 'none' = no run)")
    ap.add_argument("--jobs", type=int, help="local worker processes (grid.py's default: min(cores, 2))")
    ap.add_argument("--no-reactions", action="store_true", help="passed to grid.py (builds without joint reactions)")
    ap.add_argument("--json", action="store_true", help="print every run's figures and the fit as JSON at the end")
    ap.add_argument("--add-json", nargs="+", type=Path, default=[], metavar="FILE",
                    help="also fit earlier `benchmarks/grid.py --json` runs (the last line of each FILE), "
                         "e.g. a long 37,170-simulation build made apart")
    args = ap.parse_args()
    limits = [lim for lim in args.limits if lim != "none"]
    if len(limits) + len(args.add_json) < 2:
        ap.error("need at least two grid sizes to fit a line")
    runs = []
    for path in args.add_json:
        run = json.loads(path.read_text().strip().splitlines()[-1])
        print(f"(from {path}: {run['simulations']} simulations, --limits {run['limits'] or 'default'})")
        runs.append(run)
    for lim in limits:
        cmd = [sys.executable, str(GRID), "--json"] + (["--limits", lim] if lim else [])
        if args.jobs:
            cmd += ["--jobs", str(args.jobs)]
        if args.no_reactions:
            cmd += ["--no-reactions"]
        print(f"$ {' '.join(cmd[1:])}", flush=True)
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        lines = out.strip().splitlines()
        for line in lines[:-1]:
            print("  " + line)
        runs.append(json.loads(lines[-1]))
    n = np.array([r["simulations"] for r in runs], float)
    wall = np.array([r["wall_s"] for r in runs], float)
    cpu = np.array([r["cpu_s"] for r in runs], float)
    have_total = all(r["peak_rss_total_mib"] is not None for r in runs)
    peak = np.array([r["peak_rss_total_mib"] if have_total else r["peak_rss_main_mib"] + r["peak_rss_largest_worker_mib"]
                     for r in runs], float)
    store = np.array([r["store_mib"] for r in runs], float)
    print()
    print(f"{'simulations':>12} {'wall s':>8} {'CPU s':>8} {'peak MiB':>9} {'store MiB':>10}")
    for row in zip(n, wall, cpu, peak, store):
        print(f"{row[0]:12.0f} {row[1]:8.1f} {row[2]:8.1f} {row[3]:9.0f} {row[4]:10.0f}")
    a, b, rw = fit(n, wall)
    ac, bc, _ = fit(n, cpu)
    c, d, rm = fit(n, peak)
    sa, sb, _ = fit(n, store)
    what = "main + workers, sampled sum" if have_total else "main + largest worker, ru_maxrss"
    print()
    print(f"wall time  = {a:7.2f} s   + {1000 * b:7.3f} ms  per simulation   (RMS residual {rw:.2f} s)")
    print(f"CPU time   = {ac:7.2f} s   + {1000 * bc:7.3f} ms  per simulation")
    print(f"peak RSS   = {c:7.0f} MiB + {d:7.4f} MiB per simulation   (RMS residual {rm:.0f} MiB; {what})")
    print(f"store size = {sa:7.1f} MiB + {1024 * sb:7.1f} KiB per simulation")
    peak_full = c + d * FULL_GRID_SIMULATIONS
    print(f"extrapolated to {FULL_GRID_SIMULATIONS:,} simulations: wall {a + b * FULL_GRID_SIMULATIONS:.0f} s, "
          f"peak RSS {peak_full:.0f} MiB, store {sa + sb * FULL_GRID_SIMULATIONS:.0f} MiB")
    growth = d * (n.max() - n.min())
    flat = abs(growth) <= max(0.1 * c, 3 * rm)
    print(f"memory over the sizes measured: {growth:+.0f} MiB from {n.min():.0f} to {n.max():.0f} simulations "
          f"→ {'FLAT' if flat else 'GROWING'} (before streaming: +0.44 MiB per simulation)")
    if args.json:
        print(json.dumps({"runs": runs, "wall_s_per_simulation": b, "cpu_s_per_simulation": bc,
                          "peak_mib_per_simulation": d, "peak_mib_intercept": c, "flat": bool(flat)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
