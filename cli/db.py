"""`solver db info`: schema version, counts and provenance of a store."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

def cmd_db_info(args) -> int:
    from exopareto.store import default_db_path, store_info

    info = store_info(args.db or default_db_path())
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    else:
        print(f"store {info['db']} — schema version {info['schema_version']}")
        for source, conds in info["simulations"].items():
            for cond, devs in conds.items():
                print(f"  {source:10s} {cond:7s} " + "  ".join(f"{d}={n}" for d, n in devs.items()))
        for source, prov in info["provenance"].items():
            print(f"  provenance[{source}]: " + ", ".join(f"{k}={v}" for k, v in prov.items() if k != "solver_options"))
    return 0


def register(sub) -> None:
    p = sub.add_parser("db", help="store utilities")
    dsub = p.add_subparsers(dest="db_command", metavar="SUBCOMMAND")
    q = dsub.add_parser("info", help="schema version, counts per source/condition/device, provenance")
    q.add_argument("--db", type=Path, help="store file (default $EXOPARETO_DB or ./exopareto.duckdb)")
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=cmd_db_info)
