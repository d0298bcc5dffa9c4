"""Benchmark: the full grid on the real data (run on demand, not in the test suite).

    python benchmarks/grid.py [--jobs 2] [--frames 500] [--db /tmp/bench.duckdb]

Prints total wall time, simulations/s, frames/s (QP frames solved), peak memory (RSS of this process
and its workers), and the time of one simulation (one trial × one configuration incl. geometry),
with its ratio to OpenSim CMC on one gait cycle.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

from exopareto.solver import build
from exopareto.solver.grid import UNASSISTED, Configuration, standard_grid
from exopareto.solver.simulate import SolverOptions, simulate_trial

#: OpenSim CMC on one gait cycle, MEASURED by `python benchmarks/opensim_compare.py --cmc` (OpenSim 4.6,
#: Gait10dof18musc: 10 DOF, 18 muscles, 1.235 s cycle): 187 CPU-s on this 2-core machine (README of
#: the example: about 100 CPU-s). The 3-D 80-muscle model of the study is slower, so the ratio is a
#: lower bound (override with --cmc-seconds).
CMC_SECONDS_PER_CYCLE = 187.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=build.default_jobs())
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--db", type=Path)
    ap.add_argument("--cmc-seconds", type=float, default=CMC_SECONDS_PER_CYCLE,
                    help="OpenSim CMC time per gait cycle, s (default: measured, Gait10dof18musc)")
    ap.add_argument("--no-reactions", action="store_true",
                    help="skip the joint reaction forces (for the cost of computing and storing them)")
    args = ap.parse_args()
    opts = SolverOptions(n_frames=args.frames, joint_reactions=not args.no_reactions)
    db = args.db or Path(tempfile.mkdtemp()) / "bench.duckdb"

    from exopareto.datasets import bonab2021
    trial = bonab2021.load_trials(n_frames=opts.n_frames)[0]
    simulate_trial(trial, [UNASSISTED], opts)  # warm up: model build, caches
    t = time.perf_counter()
    reps = 5
    for _ in range(reps):
        simulate_trial(trial, [Configuration("mono", "Cb", 50.0, 60.0)], opts)
    one = (time.perf_counter() - t) / reps

    t = time.perf_counter()
    summary = build.build_db(db, jobs=args.jobs, options=opts)
    wall = time.perf_counter() - t
    n = summary["simulations"]
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(f"grid: {n} simulations ({summary['trials']} trials × {summary['configurations_per_trial']} configs), "
          f"{opts.n_frames} frames each, jobs={args.jobs}, joint reactions {'on' if opts.joint_reactions else 'off'}")
    print(f"total wall time      {wall:8.2f} s  (load {summary['load_s']:.2f}, solve {summary['solve_s']:.2f}, "
          f"write {summary['write_s']:.2f})")
    print(f"simulations/s        {n / wall:8.1f}")
    print(f"frames/s             {n * opts.n_frames / summary['solve_s']:8.0f}  (QP frames, solve phase)")
    print(f"peak RSS             {self_kb / 1024:8.0f} MiB (main), {child_kb / 1024:.0f} MiB (largest worker)")
    print(f"one simulation       {one * 1000:8.1f} ms  (trial {trial.subject_id}/{trial.trial}, mono Cb, "
          f"{opts.n_frames} frames, geometry included)")
    print(f"vs OpenSim CMC       {args.cmc_seconds / one:8.0f}× faster than {args.cmc_seconds:.0f} s per cycle "
          f"(CMC measured on Gait10dof18musc, benchmarks/opensim_compare.py --cmc)")
    print(f"status counts        {summary['status_counts']}")
    print(f"store                {db} ({Path(db).stat().st_size / 2**20:.1f} MiB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
