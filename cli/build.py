"""`solver build-db`: solve the whole grid and write the store."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import jsonout
from .options import UNITS, add_force_option, add_solver_options, check_target_store, solver_options


def cmd_build(args) -> int:
    from exopareto.solver import build
    from exopareto.solver.grid import parse_limits
    from exopareto.store import default_db_path

    opts = solver_options(args)
    extra = parse_limits(args.limits) if args.limits is not None else None
    db = args.db or default_db_path()
    check_target_store(db, args.force)
    if getattr(args, "model", None):
        from exopareto.solver.opensim_simulate import build_db_opensim

        from .run import _tension, opensim_trial

        progress = None if args.quiet else build.progress_printer(sys.stderr)
        summary = build_db_opensim(db, [opensim_trial(args, opts.n_frames)], extra_limits=extra, options=opts,
                                   progress=progress, force=args.force, **_tension(args))
        return _report(summary, args)
    jobs = args.jobs or build.default_jobs()
    if jobs < 1:
        raise ValueError(f"--jobs {jobs}: must be ≥ 1")
    progress = None if args.quiet else build.progress_printer(sys.stderr)
    if args.executor == "dask" and not args.scheduler:
        raise ValueError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    if args.scheduler and args.executor != "dask":
        raise ValueError("--scheduler is for --executor dask")
    summary = build.build_db(db, args.data, extra_limits=extra, jobs=jobs, options=opts, progress=progress,
                             executor=args.executor, scheduler=args.scheduler,
                             force=args.force, trial_filter=trial_filter(args),
                             max_simulations=args.max_simulations,
                             measured_metabolics=args.measured_metabolics)
    return _report(summary, args)


def _report(summary: dict, args) -> int:
    if args.json:
        print(jsonout.dumps(summary, indent=2))
    else:
        units = (f", {summary['work_units']} work units, {summary['executor']}" if "work_units" in summary else "")
        times = (f"start-up {summary['load_s']:.1f} s, solve + streamed writes {summary['solve_s']:.1f} s of which "
                 f"writing {summary['write_s']:.1f} s, finish {summary['finish_s']:.1f} s" if "finish_s" in summary
                 else f"solve {summary['solve_s']:.1f} s, write {summary['write_s']:.1f} s")
        print(f"wrote {summary['simulations']} simulations ({summary['trials']} trials × "
              f"{summary['configurations_per_trial']} configurations{units}) to {summary['db']} in "
              f"{summary['total_s']:.1f} s ({times}); status {summary['status_counts']}")
    return 0


def trial_filter(args):
    """``--subjects``/``--conditions`` → a predicate on trials (None: every trial)."""
    subjects = {s.strip().zfill(2) for s in args.subjects.split(",") if s.strip()} if args.subjects else None
    conditions = {c.strip() for c in args.conditions.split(",") if c.strip()} if args.conditions else None
    if conditions and not conditions <= {"noload", "loaded"}:
        raise ValueError(f"--conditions {args.conditions!r}: expected noload, loaded or both (comma list)")
    if subjects is None and conditions is None:
        return None
    return lambda t: (subjects is None or t.subject_id in subjects) and (conditions is None or t.condition in conditions)


def register(sub) -> None:
    p = sub.add_parser("build-db", help="solve the whole grid and write the DuckDB store",
                       description="Solve unassisted + mono/bi × (ideal + limits) for every trial and write the store "
                                   "atomically (temporary file renamed into place on success; other sources kept). "
                                   "Results are streamed into the store in work units (trial × up to 128 "
                                   "configurations) as they finish, so memory stays flat for any grid size.\n"
                                   + UNITS, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--db", type=Path, help="store file (default $EXOPARETO_DB or ./exopareto.duckdb)")
    p.add_argument("--jobs", type=int, help="local worker processes (default: min(cores, 2))")
    p.add_argument("--executor", choices=["local", "dask"], default="local",
                   help="'local' process pool (default) or 'dask' (Dask distributed cluster; needs the "
                        "optional extra exopareto[dask] here and exopareto on the workers)")
    p.add_argument("--scheduler", help="Dask scheduler address for --executor dask, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--limits", help="extra torque limits, N·m: 'start:stop:step' (e.g. 30:70:2) or '35,45'; "
                                    "every hip × knee pair is added to the standard 70…30 grid")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument("--max-simulations", dest="max_simulations", type=int, default=None, metavar="N",
                   help="allow a grid of up to N simulations (default 100,000; a larger --limits grid is "
                        "refused before any work, with its size and estimated store size)")
    p.add_argument("--subjects", help="only these subjects, comma list (e.g. 05,07): a partial grid for quick checks "
                                      "and tests; the subset is recorded in provenance (trials_subset)")
    p.add_argument("--conditions", help="only these conditions, comma list (noload, loaded): partial grid as --subjects")
    p.add_argument("--measured-metabolics", dest="measured_metabolics", type=Path, metavar="CSV",
                   help="measured unassisted gross metabolic rates per trial (indirect calorimetry): CSV with "
                        "subject_id,trial,condition,metabolic_w_per_kg (W per kg body mass); they become the "
                        "whole-body denominator of those trials' %% reductions (default: the model's estimate)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_force_option(p)
    g = p.add_argument_group("your own OpenSim model and trial (instead of the study data)")
    from .run import add_model_argument

    add_model_argument(g)
    g.add_argument("--kinematics", type=Path, help="inverse-kinematics .mot/.sto of the model's coordinates")
    g.add_argument("--moments", type=Path, help="inverse-dynamics .sto (<coordinate>_moment), N·m")
    g.add_argument("--start-s", dest="start_s", type=float, help="heel strike starting the cycle, s")
    g.add_argument("--end-s", dest="end_s", type=float, help="next heel strike of the same leg, s")
    g.add_argument("--mass-kg", dest="mass_kg", type=float, help="body mass, kg (default the model's total mass)")
    g.add_argument("--toe-off-s", dest="toe_off_s", type=float, help="toe-off of that leg, s (else estimated)")
    g.add_argument("--side", choices=["r", "l"], default="r", help="primary leg (default r)")
    g.add_argument("--subject", help="subject label (default 'lab')")
    g.add_argument("--trial", type=int, help="trial number (default 1)")
    g.add_argument("--condition", choices=["noload", "loaded"], help="condition (default noload)")
    add_solver_options(p)
    p.set_defaults(func=cmd_build)
