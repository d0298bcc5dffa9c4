"""`solver` command line: dispatches to the sub-command modules.

Each module in ``COMMAND_MODULES`` exposes ``register(subparsers)``, which adds its parsers and
sets ``func`` (called with the parsed args, returns an exit code). Known errors (bad data, store
problems) print one clear line and exit 2; ``--traceback`` shows the full stack instead.
"""

from __future__ import annotations

import argparse
import sys
import time

#: perf_counter() when the command line was imported (fallback start of `startup_time_s`).
IMPORTED_AT = time.perf_counter()

from . import build, data, db, model, reference, report, reproduce, run, validate

#: One module per command group; each exposes ``register(subparsers)``.
COMMAND_MODULES = (
    data,       # solver data check
    model,      # solver model info
    run,        # solver run
    build,      # solver build-db
    db,         # solver db info
    reference,  # solver import-reference
    report,     # solver report
    validate,   # solver validate opensim
    reproduce,  # solver reproduce
)

DESCRIPTION = """\
exopareto solver — assisted-CMC muscle-redundancy grid for hip–knee exoskeletons.

Units used throughout: angles rad (data files in degrees), angular speed rad/s, torque N·m
(absolute, per actuator, not per kg), power W per actuator in profiles and W/kg of body mass
(both legs summed) in scalars, metabolic rate W/kg of body mass (gross: basal 1.2 W/kg + both
legs' modelled muscles), time in % gait cycle (0 = primary-leg heel strike).
"""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="solver", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--traceback", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """Raised in the main thread by SIGTERM, so it unwinds exactly like Ctrl-C (SIGINT)."""


def _on_sigterm(signum, frame):  # noqa: ARG001
    raise Terminated()


def install_signal_handlers() -> None:
    """SIGTERM behaves like SIGINT: the running command unwinds (temporary files removed, worker
    processes terminated, the previous store untouched) and exits 143."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)


def _one_line(exc: BaseException) -> str | None:
    """The one-line message of a known error (bad data, store, OS, DuckDB), or None."""
    from exopareto.datasets.errors import DataError
    from exopareto.store import StoreError

    if isinstance(exc, (DataError, StoreError, ValueError)):
        return str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if isinstance(exc, ImportError) and "pip install" in str(exc):   # a missing optional extra
        return str(exc).strip().splitlines()[0]
    if isinstance(exc, OSError):
        where = " → ".join(str(f) for f in (exc.filename, exc.filename2) if f)
        what = exc.strerror or str(exc)
        return f"{where}: {what}" if where else what
    try:
        import duckdb
    except ImportError:  # pragma: no cover
        return None
    if isinstance(exc, duckdb.Error):
        return f"DuckDB: {str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__}"
    return None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 1
    install_signal_handlers()
    try:
        return int(args.func(args) or 0)
    except Terminated:
        print("terminated (SIGTERM); nothing was written", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("interrupted; nothing was written", file=sys.stderr)
        return 130
    except BrokenPipeError:   # output piped into e.g. `head`, which closed early: not an error
        import os

        import contextlib

        with contextlib.suppress(OSError):   # no second error at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except Exception as exc:  # noqa: BLE001 - turn known errors into one clear line
        line = None if args.traceback else _one_line(exc)
        if line is None:
            raise
        print(f"error: {line}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
