"""`solver report`: the design study's tables from a store (docs/calculator.md).

Thin: parses flags into :class:`~exopareto.calculator.settings.Settings` and calls
:mod:`exopareto.calculator.report`.
"""

from __future__ import annotations

import argparse
import json

from exopareto.calculator.settings import Settings


def settings_from_args(args: argparse.Namespace, condition: str = "noload") -> Settings:
    """Settings from the report's command-line flags (unset flags keep the defaults)."""
    kw = {"condition": condition}
    for flag, name in (("motor_torque", "motor_peak_torque_nm"), ("rotor_inertia", "rotor_inertia_kg_m2"),
                       ("motor_mass", "motor_mass_kg"), ("placement", "placement"),
                       ("ratio_hip", "transmission_ratio_hip"), ("ratio_knee", "transmission_ratio_knee"),
                       ("thigh_length", "thigh_length_m"), ("browning", "browning_variant")):
        v = getattr(args, flag, None)
        if v is not None:
            kw[name] = v
    return Settings(**kw).validate()


def _cmd_report(args: argparse.Namespace) -> int:
    """`solver report`: build the report from a store and print it (text or JSON)."""
    from exopareto.calculator.core import load_grid
    from exopareto.calculator.report import DEFAULT_DESIGNS, build_report, format_report
    from exopareto.store import default_db_path

    db = args.db or default_db_path()
    grid = load_grid(db, args.source)
    conds = ("noload", "loaded") if args.condition in (None, "both") else (args.condition,)
    base = settings_from_args(args, conds[0])
    rep = build_report(grid, base, eta_max=args.eta, conditions=conds,
                       designs=args.design or DEFAULT_DESIGNS)
    if args.json:
        print(json.dumps(rep, indent=2, default=str))
    else:
        print(format_report(rep))
    return 0


def register(subparsers) -> None:
    r = subparsers.add_parser(
        "report",
        help="print the study's tables (ideal devices, fronts, regeneration, penalties, MAF)",
        description="Tables of the design study from a store, for one source. Power W/kg of body "
                    "mass (both legs, hip + knee), reductions % of the unassisted rate, MAF W/kg.")
    add_report_arguments(r)
    r.set_defaults(func=_cmd_report)




def add_report_arguments(r: argparse.ArgumentParser) -> None:
    """Report options (the flags of `solver report`)."""
    r.add_argument("--db", default=None, help="store file (default: $EXOPARETO_DB or ./exopareto.duckdb)")
    r.add_argument("--source", default="exopareto", help="source: exopareto | reference (default exopareto)")
    r.add_argument("--condition", choices=("noload", "loaded", "both"), default="both",
                   help="condition(s) to report (default both)")
    r.add_argument("--eta", type=float, default=0.65,
                   help="maximum regeneration efficiency η of the regeneration range, and the η used "
                        "for the non-dominated designs and MAF with regeneration (default 0.65)")
    r.add_argument("--motor-torque", type=float, default=None, help="motor peak torque T_m, N·m (default 2)")
    r.add_argument("--rotor-inertia", type=float, default=None, help="rotor inertia I_m, kg·m² (default 5.06e-4)")
    r.add_argument("--motor-mass", type=float, default=None, help="extra mass per motor, kg (default 0)")
    r.add_argument("--placement", choices=("mono_knee", "mono_thigh", "mono_shank"), default=None,
                   help="mono-articular knee-unit placement (default mono_knee)")
    r.add_argument("--ratio-hip", type=float, default=None, help="fixed hip transmission ratio (default T_limit/T_m)")
    r.add_argument("--ratio-knee", type=float, default=None, help="fixed knee transmission ratio")
    r.add_argument("--thigh-length", type=float, default=None, help="thigh length l_thigh, m (default 0.40)")
    r.add_argument("--browning", choices=("anchored", "verbatim"), default=None,
                   help="Browning penalty variant (default anchored; see docs/calculator.md)")
    r.add_argument("--design", action="append", default=None, metavar="DEVICE:LABEL",
                   help="design whose MAF to report, e.g. mono:Cb (repeatable; default mono:Cb bi:Ec)")
    r.add_argument("--json", action="store_true", help="print JSON (keys in docs/calculator.md)")
