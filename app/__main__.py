"""``exopareto [--db FILE] [--snapshot OUT.svg] [--set name=value ...]`` (also ``python -m exopareto.app``)."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

DESCRIPTION = """\
exopareto — design calculator for hip–knee exoskeletons (Textual terminal app).

Opens a store written by `solver build-db` or `solver import-reference` and recomputes the
configuration table, the Pareto plot and the profile comparison for the inputs you set.
Store path: --db, else $EXOPARETO_DB, else ./exopareto.duckdb. Press ? in the app for help.
"""

EPILOG = """\
--set names: any setting of the calculator's parameter table (docs/calculator.md,
"Settings"), in the unit of its name (e.g.
regen_efficiency=0.5 is η = 50 %, motor_mass_kg=0.4, transmission_ratio_hip=auto,
placement=mono_thigh, condition=loaded), and view options source=NAME, design_a=mono:Cb,
design_b=bi:Ec (the defaults: the reference study's case study), quantity=torque|power|muscle,
joint=hip|knee, pareto=penalised|net|raw, sort=COLUMN[:desc] (see docs/app.md). A design that
is not in the grid, or an unknown setting or key, is an error. --preset study|consistent picks
the defaults of the calculator's settings (docs/calculator.md#presets).
"""

DEFAULT_SNAPSHOT_SIZE = (180, 52)


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 180x52)") from None
    if not sep or size[0] < 40 or size[1] < 12:
        raise argparse.ArgumentTypeError(f"{text!r}: at least 40x12")
    return size


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exopareto", description=DESCRIPTION, epilog=EPILOG,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--db", type=Path, default=None,
                   help="store file (default: $EXOPARETO_DB or ./exopareto.duckdb)")
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="NAME=VALUE",
                   help="initial setting or view option (repeatable; see below)")
    p.add_argument("--export-dir", type=Path, default=None,
                   help="folder for `e` CSV exports (default: the current directory)")
    p.add_argument("--snapshot", type=Path, default=None, metavar="OUT.svg",
                   help="render the screen headless with these settings, write an SVG, exit")
    p.add_argument("--size", type=_size, default=DEFAULT_SNAPSHOT_SIZE, metavar="WxH",
                   help="terminal size of --snapshot (default 180x52)")
    p.add_argument("--preset", choices=("study", "consistent"), default="study",
                   help="defaults of the settings: the reference study's post-processing (study, default) "
                        "or our physically consistent choices (consistent); --set overrides either")
    p.add_argument("--keys", default="", metavar="K1,K2",
                   help="with --snapshot: keys to press first, comma-separated Textual key names "
                        "(e.g. 'question_mark' for the help screen, 't,j' for knee power)")
    return p


async def snapshot(app, out: Path, size: tuple[int, int], keys: tuple[str, ...] = ()) -> None:
    """Run ``app`` headless at ``size``, press ``keys``, save an SVG screenshot to ``out``."""
    async with app.run_test(size=size) as pilot:
        await pilot.pause()
        for key in keys:
            await pilot.press(key)
            await pilot.pause()
        await pilot.pause(0.05)
        out.parent.mkdir(parents=True, exist_ok=True)
        app.save_screenshot(filename=out.name, path=str(out.parent.resolve()))


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        from exopareto.app.overrides import apply_overrides, check_keys, parse_set
        from exopareto.app.session import check_designs
        from exopareto.calculator.settings import Settings

        overrides = parse_set(args.sets)
        apply_overrides(Settings.from_preset(args.preset), overrides)  # refuse a bad --set first
        keys = check_keys(k.strip() for k in args.keys.split(",") if k.strip())
        check_designs(args.db, overrides, args.preset)   # a --set design must be in the grid
    except ValueError as exc:
        print(f"exopareto: error: {exc}", file=sys.stderr)
        return 2
    if args.snapshot is not None and (args.snapshot.is_dir() or args.snapshot.name in ("", ".", "..")):
        print(f"exopareto: error: --snapshot {args.snapshot}: is a directory; give a file name "
              f"(e.g. {args.snapshot / 'exopareto.svg'})", file=sys.stderr)
        return 2
    from exopareto.app.app import ExoParetoApp

    app = ExoParetoApp(db_path=args.db, overrides=overrides, export_dir=args.export_dir, preset=args.preset)
    if args.snapshot is not None:
        try:
            asyncio.run(snapshot(app, args.snapshot, args.size, keys))
        except OSError as exc:
            print(f"exopareto: error: --snapshot {args.snapshot}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        where = "store problem: " + app.problem.title if app.problem else "main screen"
        print(f"wrote {args.snapshot} ({where})")
        return 0 if app.problem is None else 1
    app.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
