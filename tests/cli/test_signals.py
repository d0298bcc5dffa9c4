"""Issue 23, class 4: every SIGTERM ends `solver` with exit 143 (SIGINT: 130) promptly, one line, no
traceback, and the line says truthfully whether the store was written.

Each case runs the `solver` program (``cli.main()`` with no argv, as the entry point does) in a
subprocess whose command is a small function made here that puts the signal exactly where the
fault campaign (scripts/fault_campaign.py --hostile --classes signals) found it could land: inside
an import, inside a library that turns the exception into its own or swallows it, during a slow
unwinding, after the new store was renamed into place, while the program leaves.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

PROLOGUE = """
import argparse, os, signal, sys, time
import exopareto.cli as cli

def run(cmd):
    cli.build_parser = lambda argv: (lambda p: (p.set_defaults(func=cmd), p)[1])(argparse.ArgumentParser())
    sys.argv = ['solver']
    cli.main()
    print('main() returned', flush=True)   # never: the program leaves from inside main()
"""


def _solver(tmp_path: Path, body: str, timeout_s: float = 30.0) -> tuple[int, str, str, float]:
    f = tmp_path / "prog.py"
    f.write_text(PROLOGUE + textwrap.dedent(body))
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, str(f)], capture_output=True, text=True, timeout=timeout_s,
                       cwd=tmp_path, env={"PYTHONPATH": str(tmp_path), **_env()})
    return r.returncode, r.stdout, r.stderr, time.monotonic() - t0


def _env() -> dict:
    import os

    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


EXTENSION_LIKE = """
import importlib.machinery, importlib.util, os, signal, sys, time

class Loader(importlib.machinery.ExtensionFileLoader):
    # runs Python code inside exec_module, as a C extension's initialisation does when it builds
    # enums or registers types (pybind11: mujoco, DuckDB)
    def create_module(self, spec):
        return None
    def exec_module(self, module):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.3)                           # the signal is pending during the initialisation
        open('init-completed', 'w').close()

def import_extension_like():
    spec = importlib.util.spec_from_loader('fake_ext', Loader('fake_ext', 'fake_ext.so'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
"""


def test_a_signal_inside_a_c_extensions_initialisation_is_handled_once_it_is_done(tmp_path):
    """An exception raised inside a C extension's initialisation can abort the interpreter
    (pybind11 turns it into std::terminate: the campaign's exit -6 at start-up; mujoco's into
    "ImportError: initialization failed"). The initialisation runs to its end, then the signal
    ends the program."""
    rc, out, err, _ = _solver(tmp_path, EXTENSION_LIKE + textwrap.dedent("""
        def cmd(args):
            import_extension_like()
            time.sleep(5)    # the retried signal lands here
            return 0
        run(cmd)
        """))
    assert (tmp_path / "init-completed").exists(), err
    assert rc == 143 and "terminated (SIGTERM); nothing was written" in err and "Traceback" not in err, err


def test_a_signal_inside_a_pure_python_import_is_not_delayed(tmp_path):
    (tmp_path / "slowmod.py").write_text(
        "import os, signal, time\n"
        "os.kill(os.getpid(), signal.SIGTERM)\n"
        "time.sleep(5)\n"
        "open('import-completed', 'w').close()\n")
    rc, out, err, dt = _solver(tmp_path, """
        def cmd(args):
            import slowmod   # noqa: F401
            return 0
        run(cmd)
        """)
    assert rc == 143 and "terminated (SIGTERM); nothing was written" in err and "Traceback" not in err, err
    assert not (tmp_path / "import-completed").exists() and dt < 5


def test_sigint_turned_into_a_library_error_exits_130(tmp_path):
    """DuckDB turns a KeyboardInterrupt inside a query into its own error (seen in the campaign:
    SIGINT during `build-db` start-up → "RuntimeError: Query interrupted" traceback, exit 1)."""
    rc, out, err, _ = _solver(tmp_path, """
        def cmd(args):
            try:
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(5)
            except KeyboardInterrupt:
                raise RuntimeError("Query interrupted") from None
        run(cmd)
        """)
    assert rc == 130 and "interrupted; nothing was written" in err and "Traceback" not in err, err


def test_a_swallowed_sigterm_still_ends_the_program_143(tmp_path):
    """A library that catches the exception and carries on: the command finishes, the program
    still exits 143 (not 0: the campaign saw exit 0 1.7 s after a SIGTERM)."""
    rc, out, err, dt = _solver(tmp_path, """
        def cmd(args):
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)
            except BaseException:
                pass
            return 0
        run(cmd)
        """)
    assert rc == 143 and "terminated (SIGTERM)" in err and "main() returned" not in out, (rc, err)


def test_a_blocked_unwinding_is_ended_by_the_watchdog_with_its_temporary_file_removed(tmp_path):
    """The unwinding is stuck (a cleanup that blocks): after cli.GRACE_S the program leaves 143 and
    removes the temporary store file it was writing (store.write.PENDING)."""
    rc, out, err, dt = _solver(tmp_path, """
        from pathlib import Path
        from exopareto.store import write
        def cmd(args):
            tmp = Path('.s.duckdb.tmp-1'); tmp.write_bytes(b'x')
            write.PENDING.add(tmp.resolve())
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)
            finally:
                time.sleep(30)   # a cleanup that never ends
        run(cmd)
        """)
    from exopareto import cli

    assert rc == 143 and "terminated (SIGTERM); nothing was written" in err and "Traceback" not in err, err
    assert dt < cli.GRACE_S + 10, dt   # not the 30 s of the cleanup (process start-up included)
    assert not (tmp_path / ".s.duckdb.tmp-1").exists()


def test_a_sigterm_after_the_rename_says_the_store_was_written(tmp_path):
    """After the atomic rename the new version is complete: "nothing was written" would be false."""
    rc, out, err, _ = _solver(tmp_path, """
        from exopareto.store.write import atomic_store
        def cmd(args):
            with atomic_store('s.duckdb'):
                pass
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        run(cmd)
        """)
    assert rc == 143 and "Traceback" not in err, err
    assert f"terminated (SIGTERM) after the new version of {(tmp_path / 's.duckdb').resolve()} was already written" in err
    from exopareto import store

    assert store.inspect_store(tmp_path / "s.duckdb").readable   # and it is a readable store


def test_a_sigterm_while_the_program_leaves_is_143_not_minus_15(tmp_path):
    """Python's finalisation resets the handlers to the default action (the campaign saw -15 and
    -6 for SIGTERMs as `build-db` finished). Here the signal lands in logging.shutdown(), which
    the program runs as it leaves."""
    rc, out, err, _ = _solver(tmp_path, """
        import logging
        orig = logging.shutdown
        def shutdown(*a, **k):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.2)
            return orig(*a, **k)
        logging.shutdown = shutdown
        def cmd(args):
            print('done', flush=True)
            return 0
        run(cmd)
        """)
    assert rc == 143 and "terminated (SIGTERM)" in err and "Traceback" not in err, (rc, err)
    assert out.splitlines() == ["done"]


def test_a_usage_error_stays_exit_2_and_help_exit_0():
    """The program now leaves from inside main(): argparse's own exits keep their codes."""
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "build-db", "--no-such-option"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unrecognized arguments: --no-such-option" in r.stderr
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "usage: solver" in r.stdout


def test_the_campaign_judges_every_signal_outcome(tmp_path, monkeypatch):
    """The campaign's judge (scripts/hostile_campaign.py signal_run) can fail: a program that
    ignores SIGTERM is a finding (a hang: no exit within PROMPT_S), `solver` is not."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import hostile_campaign as hc
    from fuzzing import Stats

    st = Stats()
    o = hc.signal_run(["db", "info", "--db", str(tmp_path / "none.duckdb")], signal.SIGTERM, 0.3, None, st, "t")
    assert o.kind in ("refused", "accepted"), o   # obeyed (or finished first)
    fake = tmp_path / "deaf-python"
    fake.write_text("#!/bin/sh\ntrap '' TERM\nsleep 3\nexit 0\n")
    fake.chmod(0o755)
    monkeypatch.setattr(hc, "PY", str(fake))
    o = hc.signal_run(["db", "info"], signal.SIGTERM, 0.3, None, st, "t")
    assert o.kind == "hang", o
    # a reader killed by the default action, silently (the app): accepted only where it is expected
    mortal = tmp_path / "mortal-python"
    mortal.write_text("#!/bin/sh\nexec sleep 5\n")
    mortal.chmod(0o755)
    o = hc.signal_run([], signal.SIGTERM, 0.6, None, st, "t", program=[str(mortal)], expected=(-15, 143))
    assert o.kind == "refused" and o.detail == "killed by SIGTERM", o
    o = hc.signal_run([], signal.SIGTERM, 0.6, None, st, "t", program=[str(mortal)])
    assert o.kind == "silent", o
    assert hc._phase("[3/9 simulations]  33 %") == "solving" and hc._phase("[9/9 simulations] 100 %") == "writing / finish"
    assert hc._phase("") == "start-up / data loading" and hc._phase("x\nwrote 9 simulations") == "after the write"


def test_every_help_text_renders_without_argparse_internals():
    """A bare '%' in a help string is a format directive to argparse: build-db --help printed the
    option's internal dict (``{'option_strings': …}``) in the middle of --measured-metabolics."""
    import argparse

    from exopareto.cli import COMMANDS, build_parser

    parser = build_parser(["--help"])
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert set(COMMANDS) <= set(sub.choices)
    seen, todo = set(), list(sub.choices.values())
    while todo:
        p = todo.pop()
        if id(p) in seen:
            continue
        seen.add(id(p))
        text = p.format_help()
        assert "option_strings" not in text and "<argparse." not in text, p.prog
        todo += [c for a in p._actions if isinstance(a, argparse._SubParsersAction) for c in a.choices.values()]
    assert len(seen) >= len(COMMANDS)


def test_a_signal_while_the_program_imports_its_modules_stops_it_before_the_command(tmp_path):
    """Between the first line of exopareto.cli and main() installing its handlers (argparse's
    import, ~30 ms), Python's default SIGINT handler printed a KeyboardInterrupt traceback from
    the middle of `import argparse` (campaign); the early handlers record the signal and main()
    stops at once. (Earlier still, in the interpreter's own start-up — `site` — nothing of ours
    has run: Python's default action; the campaign counts those apart.)"""
    for sig, code, word in ((signal.SIGTERM, 143, "terminated (SIGTERM)"), (signal.SIGINT, 130, "interrupted")):
        f = tmp_path / "early.py"
        f.write_text(textwrap.dedent(f"""
            import os, signal, sys, time, argparse
            sys.orig_argv = [sys.executable, '-m', 'exopareto.cli']   # as `python -m exopareto.cli`
            import exopareto.cli as cli
            os.kill(os.getpid(), {int(sig)})   # lands before main()
            time.sleep(0.2)
            def cmd(args):
                open('command-ran', 'w').close()
                return 0
            cli.build_parser = lambda argv: (lambda p: (p.set_defaults(func=cmd), p)[1])(argparse.ArgumentParser())
            sys.argv = ['solver']
            cli.main()
            """))
        r = subprocess.run([sys.executable, str(f)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
        assert r.returncode == code and f"{word}; nothing was written" in r.stderr and "Traceback" not in r.stderr, r
        assert not (tmp_path / "command-ran").exists()


def test_importing_the_cli_from_python_code_leaves_the_signal_handlers_alone():
    code = ("import signal; before = (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT))\n"
            "import exopareto.cli\n"
            "assert (signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)) == before\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr


def test_ctrl_c_while_the_app_loads_is_one_line_and_130(tmp_path):
    """`exopareto` (the app): Ctrl-C while its modules load (before main()) printed Python's
    KeyboardInterrupt traceback from an import (campaign); now one line, exit 130, nothing run."""
    f = tmp_path / "app.py"
    f.write_text(textwrap.dedent("""
        import os, signal, sys, time
        sys.argv = ['exopareto', '--help']           # as the `exopareto` console script
        import exopareto.app.__main__ as m
        os.kill(os.getpid(), signal.SIGINT)          # lands before main()
        time.sleep(0.2)
        sys.exit(m.main())
        """))
    r = subprocess.run([sys.executable, str(f)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130 and "exopareto: interrupted" in r.stderr and "Traceback" not in r.stderr, r
    assert "usage:" not in r.stdout   # --help did not run


def test_ctrl_c_during_a_headless_app_run_ends_it_promptly(tmp_path):
    """`exopareto --snapshot`: Ctrl-C while the headless app runs exited 130 only after asyncio had
    cancelled Textual's tasks (up to 3.5 s under load, with 'never awaited' warnings); now within
    INTERRUPT_GRACE_S of the unwinding. The store is a synthetic one made here."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from synthetic_store import build_synthetic_store

    from exopareto.app import __main__ as app_main

    db = build_synthetic_store(tmp_path / "s.duckdb")
    f = tmp_path / "app.py"
    f.write_text(textwrap.dedent(f"""
        import os, signal, sys, threading, time
        sys.argv = ['exopareto', '--db', {str(db)!r}, '--snapshot', {str(tmp_path / 'x.svg')!r}]
        import exopareto.app.__main__ as m
        def later():
            time.sleep(0.5)
            os.kill(os.getpid(), signal.SIGINT)
        import asyncio
        orig_run = asyncio.run
        def run(coro, **kw):                     # the signal lands while the headless app runs
            threading.Thread(target=later, daemon=True).start()
            async def slow():
                await coro
                try:
                    await asyncio.sleep(60)      # a run that would not end by itself
                finally:
                    time.sleep(20)               # and a shutdown that takes its time (Textual's did, up to 3.5 s)
            return orig_run(slow(), **kw)
        asyncio.run = run
        sys.exit(m.main())
        """))
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, str(f)], capture_output=True, text=True, timeout=120)
    dt = time.monotonic() - t0
    assert r.returncode == 130 and "exopareto: interrupted" in r.stderr and "Traceback" not in r.stderr, r
    assert "never awaited" not in r.stderr, r.stderr
    assert dt < 15, dt   # not the 20 s of the slow shutdown (start-up included)
    assert app_main.INTERRUPT_GRACE_S <= 1.5
