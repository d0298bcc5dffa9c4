"""`solver run` start-up: only the invoked command is registered and imported, a run loads no
module it does not need (polars, DuckDB, SciPy, CasADi, Textual), and its
timings split start-up, geometry and solve (real data, one design)."""

import json
import subprocess
import sys

from exopareto.cli import COMMANDS, build_parser

RUN = ["run", "--subject", "05", "--trial", "1", "--condition", "noload", "--device", "mono", "--hip", "40",
       "--knee", "40", "--json"]


def _commands(parser) -> set[str]:
    (sub,) = [a for a in parser._actions if a.dest == "command"]
    return set(sub.choices)


def test_parser_registers_only_the_invoked_command():
    assert _commands(build_parser()) == set(COMMANDS)
    assert _commands(build_parser(["--traceback", *RUN])) == {"run"}
    assert _commands(build_parser(["model", "info"])) == {"model"}
    assert _commands(build_parser(["no-such-command"])) == set(COMMANDS)   # argparse lists them all
    assert _commands(build_parser(["--help"])) == set(COMMANDS)
    args = build_parser(RUN).parse_args(RUN)
    assert (args.command, args.device, args.hip, args.json) == ("run", "mono", "40", True)


def test_run_imports_only_what_it_needs_and_times_its_phases():
    code = ("import sys, io, contextlib, json; from exopareto.cli import main\n"
            "buf = io.StringIO()\n"
            f"with contextlib.redirect_stdout(buf): rc = main({RUN!r})\n"
            "heavy = ('polars', 'duckdb', 'scipy', 'casadi', 'textual', 'plotext')\n"
            "print(json.dumps({'rc': rc, 'out': json.loads(buf.getvalue()),\n"
            "                  'heavy': sorted(m for m in sys.modules if m in heavy or m.split('.')[0] in heavy)}))")
    res = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout)
    assert res["rc"] == 0 and res["heavy"] == []
    out = res["out"]
    # start-up (process start → data and model ready) > 0; the geometry and the solve apart
    assert out["startup_time_s"] > 0 and out["geometry_time_s"] > 0 and out["solve_time_s"] > 0
    assert out["solve_time_s"] < out["startup_time_s"]
    assert out["device"] == "mono" and out["hip_peak_torque_nm"] <= 40.0 + 1e-9
    assert 0 < out["metabolic_reduction_pct"] < 100
