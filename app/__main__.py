"""``exopareto [--db FILE] [--snapshot OUT.svg | --serve [--host H] [--port N]] [--set name=value ...]``
(also ``python -m exopareto.app``)."""

from __future__ import annotations

import sys

#: Ctrl-C while the program's modules load (before main()): recorded here, main() stops with one
#: line — Python's default handler printed a KeyboardInterrupt traceback from an import (issue 23).
_EARLY_SIGINT: list[int] = []
_EARLY_HANDLER = None
if __name__ == "__main__" or (sys.argv and sys.argv[0].rsplit("/", 1)[-1] == "exopareto"):
    import signal as _signal

    def _EARLY_HANDLER(signum, frame):  # noqa: N807, ARG001
        _EARLY_SIGINT.append(signum)

    _signal.signal(_signal.SIGINT, _EARLY_HANDLER)

import argparse  # noqa: E402 - after the early handler
import asyncio  # noqa: E402
from pathlib import Path  # noqa: E402

DESCRIPTION = """\
exopareto — design calculator for hip–knee exoskeletons (Textual terminal app).

Opens a store written by `solver build-db` or `solver import-reference` and recomputes the
configuration table, the Pareto plot and the profile comparison for the inputs you set.
Store path: --db, else $EXOPARETO_DB, else ./exopareto.duckdb. Press ? in the app for help.
--serve serves the same app to web browsers (textual-serve): every browser tab runs its own app
process on this machine; http://127.0.0.1:8000 by default, this machine only.
"""

EPILOG = """\
--set names: any setting of the calculator's parameter table (docs/calculator.md,
"Settings"), in the unit of its name (e.g.
regen_efficiency=0.5 is η = 50 %, motor_mass_kg=0.4, transmission_ratio_hip=auto,
placement=mono_thigh, condition=loaded), and view options source=NAME, design_a=mono:Cb,
design_b=bi:Ec (the defaults: the reference study's case study),
quantity=torque|power|muscle|reaction, joint=hip|knee (with quantity=reaction also
patellofemoral), pareto=penalised|net|raw, sort=COLUMN[:desc] (see docs/app.md). A design that
is not in the grid, or an unknown setting or key, is an error. --preset study|consistent picks
the defaults of the calculator's settings (docs/calculator.md#presets).
"""

DEFAULT_SNAPSHOT_SIZE = (180, 52)
#: --serve defaults: this machine only.
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8000


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 180x52)") from None
    if not sep or size[0] < 40 or size[1] < 12:
        raise argparse.ArgumentTypeError(f"{text!r}: at least 40x12")
    return size


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port number") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{port}: a TCP port is 1–65535")
    return port


def is_loopback(host: str) -> bool:
    """True when ``host`` only accepts connections from this machine (localhost, 127.0.0.0/8, ::1)."""
    import ipaddress

    if host.strip().lower() in ("localhost", "localhost.", "ip6-localhost"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def serve_command(args: argparse.Namespace) -> list[str]:
    """The command each browser session runs: this interpreter running the app on the same store,
    settings, preset and export folder (paths made absolute: sessions start in the server's
    working directory, but say where they write)."""
    from exopareto.store import default_db_path

    cmd = [sys.executable, "-m", "exopareto.app",
           "--db", str(Path(args.db if args.db is not None else default_db_path()).absolute()),
           "--preset", args.preset,
           "--export-dir", str(Path(args.export_dir if args.export_dir is not None else Path.cwd()).absolute())]
    for item in args.sets:
        cmd += ["--set", item]
    return cmd


def serve(args: argparse.Namespace) -> int:
    """``--serve``: the app in web browsers through textual-serve (Textual's web driver)."""
    import shlex

    try:
        from textual_serve.server import Server
    except ImportError:   # pragma: no cover - a dependency of the package
        print("exopareto: error: --serve needs textual-serve (python -m pip install textual-serve)",
              file=sys.stderr)
        return 2
    host = args.host
    if not is_loopback(host):
        print(f"exopareto: warning: --host {host}: the app is reachable from other machines on port "
              f"{args.port}. It has no login: anyone who can open http://{host}:{args.port} sees the "
              f"store and can run sessions (each one a process on this machine) that write CSV exports "
              f"to {Path(args.export_dir or Path.cwd()).absolute()}. Use the default --host "
              f"{DEFAULT_HOST} unless this network is trusted.", file=sys.stderr)
    # the URL the page's websocket connects to: a wildcard address is not one a browser can use
    shown = socket_name() if host in ("0.0.0.0", "::", "") else host
    url_host = f"[{shown}]" if ":" in shown else shown
    public_url = f"http://{url_host}:{args.port}"
    command = shlex.join(serve_command(args))
    print(f"exopareto: serving {args.db or 'the default store'} on {public_url} (Ctrl+C stops)", file=sys.stderr)
    Server(command, host=host, port=args.port, title="exopareto", public_url=public_url).serve()
    return 0


def socket_name() -> str:
    import socket

    return socket.getfqdn()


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
    p.add_argument("--serve", action="store_true",
                   help="serve the app to web browsers (textual-serve) instead of this terminal; "
                        "Ctrl+C stops the server")
    p.add_argument("--host", default=DEFAULT_HOST,
                   help=f"with --serve: address to listen on (default {DEFAULT_HOST}: this machine only; "
                        "any other address warns: the app has no login)")
    p.add_argument("--port", type=_port, default=DEFAULT_PORT,
                   help=f"with --serve: TCP port (default {DEFAULT_PORT})")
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
        await app.workers.wait_for_complete()   # the store's integrity check (its warning is shown)
        await pilot.pause(0.05)
        out.parent.mkdir(parents=True, exist_ok=True)
        app.save_screenshot(filename=out.name, path=str(out.parent.resolve()))


def _main(argv: list[str] | None = None) -> int:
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
    if args.serve:
        if args.snapshot is not None or keys:
            print("exopareto: error: --serve cannot be combined with --snapshot or --keys", file=sys.stderr)
            return 2
        return serve(args)
    if (args.host, args.port) != (DEFAULT_HOST, DEFAULT_PORT):
        print("exopareto: error: --host and --port need --serve", file=sys.stderr)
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


def main(argv: list[str] | None = None) -> int:
    """The `exopareto` program; Ctrl-C before the app has taken the terminal (while its modules
    load, ~2 s) is one line and exit 130, not Python's KeyboardInterrupt traceback (issue 23)."""
    import signal

    if _EARLY_HANDLER is not None and signal.getsignal(signal.SIGINT) is _EARLY_HANDLER:
        try:
            signal.signal(signal.SIGINT, signal.default_int_handler)   # Ctrl-C raises again from here
        except ValueError:   # pragma: no cover - not the main thread
            pass
    args = sys.argv[1:] if argv is None else list(argv)
    previous = None
    if any(a == "--snapshot" or a.startswith("--snapshot=") for a in args):
        previous = _bounded_interrupt(program=argv is None)
    try:
        if _EARLY_SIGINT:
            raise KeyboardInterrupt
        return _main(argv)
    except KeyboardInterrupt:
        print("exopareto: interrupted", file=sys.stderr)
        return 130
    finally:
        if previous is not None:   # called from Python code: its own handler back
            signal.signal(signal.SIGINT, previous)


#: how long a headless run (--snapshot) may take to unwind after Ctrl-C before it leaves anyway, s
INTERRUPT_GRACE_S = 1.0


def _bounded_interrupt(program: bool):
    """Ctrl-C in a headless run (--snapshot, no terminal taken): raise KeyboardInterrupt as usual,
    and when run as the program leave with 130 after :data:`INTERRUPT_GRACE_S` — asyncio cancelling
    Textual's tasks took up to 3.5 s under load (campaign) and printed "coroutine … was never
    awaited" warnings. The interactive app is not affected (Textual reads Ctrl-C as a key)."""
    import signal
    import threading
    import warnings

    if threading.current_thread() is not threading.main_thread():
        return None

    def leave() -> None:
        import os
        import time

        time.sleep(INTERRUPT_GRACE_S)
        try:
            sys.stderr.write("exopareto: interrupted\n")
            sys.stderr.flush()
        finally:
            os._exit(130)

    def on_sigint(signum, frame):  # noqa: ARG001
        warnings.simplefilter("ignore")
        if program:
            threading.Thread(target=leave, daemon=True).start()
        raise KeyboardInterrupt

    return signal.signal(signal.SIGINT, on_sigint)


if __name__ == "__main__":
    sys.exit(main())
