"""`solver build-db`: solve the whole grid and write the store."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .options import UNITS, add_solver_options, solver_options


def cmd_build(args) -> int:
    from exopareto.solver import build
    from exopareto.solver.grid import parse_limits
    from exopareto.store import default_db_path

    opts = solver_options(args)
    extra = parse_limits(args.limits) if args.limits else None
    db = args.db or default_db_path()
    jobs = args.jobs or build.default_jobs()
    progress = None if args.quiet else build.progress_printer(sys.stderr)
    summary = build.build_db(db, args.data, extra_limits=extra, jobs=jobs, options=opts, progress=progress)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"wrote {summary['simulations']} simulations ({summary['trials']} trials × "
              f"{summary['configurations_per_trial']} configurations) to {summary['db']} in {summary['total_s']:.1f} s "
              f"(solve {summary['solve_s']:.1f} s, write {summary['write_s']:.1f} s); status {summary['status_counts']}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("build-db", help="solve the whole grid and write the DuckDB store",
                       description="Solve unassisted + mono/bi × (ideal + limits) for every trial and write the store "
                                   "atomically (temporary file renamed into place on success; other sources kept).\n"
                                   + UNITS, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--db", type=Path, help="store file (default $EXOPARETO_DB or ./exopareto.duckdb)")
    p.add_argument("--jobs", type=int, help="worker processes (default: min(cores, 2))")
    p.add_argument("--limits", help="extra torque limits, N·m: 'start:stop:step' (e.g. 30:70:2) or '35,45'; "
                                    "every hip × knee pair is added to the standard 70…30 grid")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_solver_options(p)
    p.set_defaults(func=cmd_build)
