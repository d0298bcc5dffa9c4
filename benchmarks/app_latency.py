"""Latency of the app from an input change to the updated table (headless Textual pilot).

For N changes (default 100) of the inputs panel (η, extra motor mass, rotor inertia, thigh length,
in turn, each a new valid value) it measures

* input → table: from setting the field's text to the end of ``MainScreen.recompute`` (field
  validation, ``Settings.validate``, ``calculator.chain.run_model``, table rows rebuilt, Pareto plot
  data set), and
* input → screen: until the end of the first screen repaint (compositor update, headless) after
  the table was updated, i.e. until the new numbers are on screen,

and prints p50 / p95 / max in ms. Target p95 ≤ 50 ms, goal 16 ms (one frame at 60 Hz).

    python benchmarks/app_latency.py [--db FILE] [--n 100] [--size 180x52]

Without --db it imports the real reference grid (``solver import-reference``) into a temporary
store first.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from exopareto.calculator.parameters import PARAMETERS  # noqa: E402

_ETA, _I_M = PARAMETERS["regen_efficiency"], PARAMETERS["rotor_inertia_kg_m2"]
#: (field, values cycled through, as typed) — every step changes one field to a new valid value
#: (η up to its upper bound; the rotor inertia back to its default).
CHANGES = (
    ("regen_efficiency", ("10", "25", "40", _ETA.format(_ETA.maximum), "0")),
    ("motor_mass_kg", ("0.2", "0.5", "0.8", "0")),
    ("rotor_inertia_kg_m2", ("0.0003", "0.0008", _I_M.format(_I_M.default))),
    ("thigh_length_m", ("0.38", "0.42", "0.4")),
)


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0–100)."""
    s = sorted(values)
    k = max(0, min(len(s) - 1, int(round(q / 100.0 * len(s) + 0.5)) - 1))
    return s[k]


async def run(db: Path, n: int, size: tuple[int, int]) -> dict[str, list[float]]:
    from exopareto.app.app import ExoParetoApp, MainScreen
    from exopareto.app.widgets.inputs_panel import input_id

    app = ExoParetoApp(db)
    to_table: list[float] = []
    to_screen: list[float] = []
    evaluate: list[float] = []
    painted: list[float] = []
    async with app.run_test(size=size) as pilot:
        await pilot.pause()
        main = app.screen
        if not isinstance(main, MainScreen):
            raise SystemExit(f"store {db} did not open: {app.problem}")
        inputs = {f: main.query_one(f"#{input_id(f)}") for f, _ in CHANGES}
        repaint = main._compositor_refresh  # record when each screen repaint ends

        def timed_repaint() -> None:
            repaint()
            painted.append(time.perf_counter())

        main._compositor_refresh = timed_repaint
        step = 0
        while len(to_table) < n:
            field, values = CHANGES[step % len(CHANGES)]
            text = values[(step // len(CHANGES)) % len(values)]
            step += 1
            gen = main.timing.generation
            t0 = time.perf_counter()
            inputs[field].value = text
            # poll with bare event-loop yields: pilot.pause() would post a callback to every
            # widget and delay the very messages being timed
            while main.timing.generation == gen:
                await asyncio.sleep(0)
                if time.perf_counter() - t0 > 5:
                    raise SystemExit(f"no update after setting {field}={text}")
            done = main.timing.done_at
            while not painted or painted[-1] <= done:
                await asyncio.sleep(0.0005)
            t_screen = next(t for t in painted if t > done)
            await pilot.pause()  # settle completely before the next change
            to_table.append((done - t0) * 1e3)
            to_screen.append((t_screen - t0) * 1e3)
            evaluate.append(main.timing.evaluate_ms)
        rows = main.table.row_count
    return {"input → table": to_table, "input → on screen": to_screen,
            "evaluate only": evaluate, "_rows": [rows]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--db", type=Path, default=None)
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--size", default="180x52")
    args = p.parse_args(argv)
    size = tuple(int(x) for x in args.size.lower().split("x"))
    with tempfile.TemporaryDirectory() as tmp:
        db = args.db
        if db is None:
            from exopareto.solver.reference_import import import_reference

            db = Path(tmp) / "reference.duckdb"
            import_reference(None, db, cross_check=False)
            print(f"imported the reference grid into {db}")
        res = asyncio.run(run(db, args.n, size))
    rows = res.pop("_rows")[0]
    print(f"store {args.db or 'reference grid (temporary import)'}: {rows} table rows, "
          f"{args.n} input changes, terminal {size[0]}x{size[1]}")
    for name, vals in res.items():
        print(f"  {name:<26} p50 {statistics.median(vals):6.1f} ms   p95 {percentile(vals, 95):6.1f} ms"
              f"   max {max(vals):6.1f} ms")
    p95 = percentile(res["input → table"], 95)
    verdict = "meets the goal (≤ 16 ms)" if p95 <= 16 else "meets the target (≤ 50 ms)" if p95 <= 50 \
        else "MISSES the target (> 50 ms)"
    print(f"input → table p95 {p95:.1f} ms: {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
