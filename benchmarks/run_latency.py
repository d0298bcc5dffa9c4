"""End-to-end latency of ``solver run`` for one design (issue 11 target: ≤ 0.8 s wall on 2 cores).

Runs ``solver run … --json`` N times (default 7) as fresh subprocesses (the whole process: the
interpreter, imports, data, model, geometry, solve, output) and prints min / median / max of the
wall time, the CPU time (user + sys of the child) and the JSON's own timing fields:
``startup_time_s`` (process start → data and model ready), ``geometry_time_s`` (the trial's
MuJoCo geometry) and ``solve_time_s`` (the solve only). One warm-up run first (it may fill the
start-up caches: compiled model, GRF template; docs/solver.md "Start-up").

    python benchmarks/run_latency.py [--n 7] [--python PYTHON] [-- extra solver run arguments]

Default design: ``--subject 05 --trial 1 --condition noload --device mono --hip 40 --knee 40``.
``--python`` picks the interpreter (e.g. another worktree's venv, to compare before/after on
the same machine state; runs are interleaved with ``--compare PYTHON``). The machine may be
shared: quote the median, and the load average printed with it.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

DESIGN = ["--subject", "05", "--trial", "1", "--condition", "noload", "--device", "mono",
          "--hip", "40", "--knee", "40"]


def one_run(python: str, extra: list[str]) -> dict:
    """Wall and CPU seconds of one ``solver run`` subprocess, and its JSON timing fields."""
    cmd = [python, "-m", "exopareto.cli", "run", *(extra or DESIGN), "--json"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, **{k: out.get(k) for k in
                                            ("startup_time_s", "geometry_time_s", "solve_time_s")}}


_BYTECODE_CHECK = """
import importlib.util, os, sys
mods = ["exopareto.cli.run", "exopareto.datasets.bonab2021", "exopareto.solver.model", "exopareto.solver.simulate",
        "exopareto.solver.static_opt", "exopareto.solver.reactions"]
have = 0
for m in mods:
    src = importlib.util.find_spec(m).origin
    have += os.path.exists(importlib.util.cache_from_source(src))
print(f"{have}/{len(mods)} {int(sys.flags.dont_write_bytecode)}")
"""


def bytecode_state(python: str) -> str:
    """Whether exopareto's run-path modules have cached bytecode (.pyc) for ``python``: without it
    (an editable checkout under PYTHONDONTWRITEBYTECODE=1) every run recompiles them."""
    out = subprocess.run([python, "-c", _BYTECODE_CHECK], capture_output=True, text=True)
    if out.returncode != 0:
        return "bytecode: unknown"
    have, dont_write = out.stdout.split()
    n, total = (int(x) for x in have.split("/"))
    note = ""
    if n < total and dont_write == "1":
        note = (" (PYTHONDONTWRITEBYTECODE is set: they are recompiled on every run; "
                "`python -m compileall -q cli datasets solver store` in the checkout)")
    return f"bytecode cached for {have} run-path modules{note}"


def summary(runs: list[dict], label: str) -> None:
    print(f"{label}: {len(runs)} runs")
    print(f"  {'field':16s} {'min':>8s} {'median':>8s} {'max':>8s}  (s)")
    for k in ("wall_s", "cpu_s", "startup_time_s", "geometry_time_s", "solve_time_s"):
        v = [r[k] for r in runs if r.get(k) is not None]
        if v:
            print(f"  {k:16s} {min(v):8.3f} {statistics.median(v):8.3f} {max(v):8.3f}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=7, help="runs (default 7)")
    p.add_argument("--python", default=sys.executable, help="interpreter running exopareto (default: this one)")
    p.add_argument("--compare", help="a second interpreter (e.g. another checkout's venv), runs interleaved")
    p.add_argument("extra", nargs="*", help="solver run arguments instead of the default design (after --)")
    args = p.parse_args(argv)
    pythons = [args.python] + ([args.compare] if args.compare else [])
    print(f"solver run {' '.join(args.extra or DESIGN)} --json; load average before: "
          f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}; {os.cpu_count()} CPUs")
    for py in pythons:
        one_run(py, args.extra)          # warm-up: fills the start-up caches, the page cache
    runs: dict[str, list[dict]] = {py: [] for py in pythons}
    for _ in range(args.n):
        for py in pythons:
            runs[py].append(one_run(py, args.extra))
    for py in pythons:
        summary(runs[py], f"{py} — {bytecode_state(py)}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
