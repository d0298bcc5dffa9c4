"""The issue-23 classes of the fault campaign (imported by scripts/fault_campaign.py).

Each class function tries its inputs and records one :class:`Outcome` per input (tests/fuzzing.py
kinds: refused | accepted | silent | traceback | hang | lost, plus ``sql`` — SQL from a store was
executed). A command runs as a subprocess (``python -m exopareto.cli …``) with a timeout, so a
hang is a hang and a traceback is what a user would see; cheap checks run in-process.

Classes: sql (hostile identifiers), paths (non-regular files, links, locks), tamper, signals
(SIGTERM during builds and start-up), dask (scheduler addresses, a killed worker), numbers
(overflow, odd number text, colliding limits, settings ranges), osim (implausible models, OpenSim
log vs --json), app (a store replaced while open, a writer holding the lock).
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import shutil
import signal
import socket
import stat
import subprocess
import sys
import threading
import time
from pathlib import Path

from fuzzing import Outcome, Stats

PY = sys.executable


def _cli(argv, timeout_s: float = 120.0, *, process: bool = False) -> tuple[int | None, str, str]:
    """Run ``solver ARGV``; (exit code or None on a hang, stdout, stderr).

    In this process by default (``exopareto.cli.main(argv)``, stdout/stderr captured, a SIGALRM
    after ``timeout_s`` is a hang — it also interrupts a blocking open() of a FIFO); ``process``
    runs ``python -m exopareto.cli`` instead (for what only a process shows: fd-level stdout).
    """
    if process:
        try:
            r = subprocess.run([PY, "-m", "exopareto.cli", *argv], capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None, "", ""
        return r.returncode, r.stdout, r.stderr
    import traceback

    from fuzzing import Hang, _run

    from exopareto.cli import main

    out, err = io.StringIO(), io.StringIO()

    def run():
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                return main(list(argv))
            except SystemExit as exc:
                return exc.code if isinstance(exc.code, int) else 2

    try:
        rc = _run(run, timeout_s)
    except Hang:
        return None, out.getvalue(), err.getvalue()
    except BaseException:  # noqa: BLE001 - what a user would see as a traceback
        return 99, out.getvalue(), err.getvalue() + "Traceback (most recent call last)\n" + traceback.format_exc()
    return rc, out.getvalue(), err.getvalue()


def _judge(rc, out, err, *, expect: str, target: str, what: str) -> Outcome:
    """expect: 'refuse' (exit 2, one error line), 'accept' (exit 0), 'detect' (exit 1 or 2)."""
    if rc is None:
        return Outcome("hang", target, what)
    if "Traceback (most recent call last)" in err:
        return Outcome("traceback", target, what, err.strip().splitlines()[-1][:200])
    errors = [ln for ln in err.splitlines() if "error:" in ln]
    if expect == "refuse":
        if rc == 2 and errors:
            return Outcome("refused", target, what, errors[0][:200])
        return Outcome("silent", target, what, f"exit {rc}: {(errors or err.splitlines() or [''])[0][:160]}")
    if expect == "detect":
        if rc in (1, 2):
            return Outcome("refused", target, what, (errors or out.splitlines()[-1:] or [""])[0][:200])
        return Outcome("silent", target, what, f"exit {rc}")
    if rc == 0:
        return Outcome("accepted", target, what)
    return Outcome("silent" if rc not in (1, 2) else "refused", target, what, (errors or [""])[0][:200])


def _sha(p: Path) -> str | None:
    try:
        return hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    except OSError:
        return None


# ------------------------------------------------------------------------------------------ 1 sql
HOSTILE_NAMES = [
    'x" ; COPY (SELECT 42) TO \'{sentinel}\'; SELECT count(*) FROM "x',
    "x'); COPY (SELECT 1) TO '{sentinel}'; --",
    'my"table', "it's", 'a;b', "semi;colon\nnewline", "ünïcødé", "select", "from where",
    '"', "''", "x" * 200, 'x" UNION SELECT 1 --',
]


def cls_sql(good: Path, work: Path, data_dir: Path, stats: Stats) -> int:
    """Stores with hostile table/view/column names; every reader, `--check`, the app's checks and a
    writer run over them. Returns the number of times SQL from a store was executed."""
    import duckdb

    from exopareto import store
    from exopareto.app.store_check import check_store, checksum_warning
    from exopareto.store.sql import ident

    executed = 0
    for i, raw in enumerate(HOSTILE_NAMES):
        folder = work / f"sql{i}"
        folder.mkdir(parents=True)
        sentinel = folder / "pwned.csv"
        name = raw.format(sentinel=sentinel)
        p = folder / "s.duckdb"
        p.write_bytes(good.read_bytes())
        con = duckdb.connect(str(p))
        con.execute("CREATE TABLE IF NOT EXISTS x (a INTEGER)").fetchall()
        con.execute(f"CREATE TABLE {ident(name)} ({ident(name + '_col')} INTEGER)").fetchall()
        con.execute(f"INSERT INTO {ident(name)} VALUES (1)").fetchall()
        con.execute(f"CREATE VIEW {ident(name + '_v')} AS SELECT * FROM {ident(name)}").fetchall()
        con.execute(f"CREATE INDEX {ident(name + '_i')} ON {ident(name)} ({ident(name + '_col')})").fetchall()
        con.close()
        target = f"sql:{name[:30]!r}"
        for argv, expect in ((["db", "info"], "accept"), (["db", "info", "--check"], "accept"),
                             (["db", "info", "--json"], "accept"),
                             (["report", "--source", "exopareto", "--design", "mono:Cc"], "accept"),
                             (["import-reference", "--data", str(data_dir), "--no-cross-check"], "accept")):
            rc, out, err = _cli(argv + ["--db", str(p)])
            stats.add(_judge(rc, out, err, expect=expect, target=target, what=" ".join(argv[:2])))
        for fn, what in ((lambda: check_store(p), "app check_store"), (lambda: checksum_warning(p), "app checksum")):
            try:
                res = fn()
                stats.add(Outcome("accepted" if res is None else "silent", target, what, str(res)[:160]))
            except Exception as exc:  # noqa: BLE001
                stats.add(Outcome("traceback", target, what, repr(exc)[:200]))
        con = duckdb.connect(str(p), read_only=True)
        kept = con.execute(f"SELECT count(*) FROM {ident(name)}").fetchall() == [(1,)]
        con.close()
        if not kept:
            stats.add(Outcome("lost", target, "writer", "the user table was not carried"))
        if sentinel.exists():
            executed += 1
            stats.add(Outcome("sql", target, "any", "the store's SQL was executed"))
        # the same store as the app's and writers' in-process API
        try:
            with store.atomic_store(p, "extra") as c2:
                c2.execute("INSERT INTO provenance VALUES ('extra', 'k', 'v')").fetchall()
            stats.add(Outcome("accepted", target, "atomic_store"))
        except Exception as exc:  # noqa: BLE001
            stats.add(Outcome("traceback", target, "atomic_store", repr(exc)[:200]))
        if sentinel.exists() and executed == 0:
            executed += 1
    return executed


# ---------------------------------------------------------------------------------------- 2 paths
def cls_paths(good: Path, work: Path, data_dir: Path, stats: Stats) -> None:
    import duckdb  # noqa: F401

    from exopareto import store

    readers = [["db", "info"], ["db", "info", "--check"], ["report", "--source", "exopareto"]]
    writer = ["import-reference", "--data", str(data_dir), "--no-cross-check"]

    def case(name: str, make, expect_reader: str, expect_writer: str, after=None):
        folder = work / f"path_{name}"
        folder.mkdir(parents=True)
        p, keep = make(folder)
        for argv in readers:
            rc, out, err = _cli(argv + ["--db", str(p)], timeout_s=60)
            stats.add(_judge(rc, out, err, expect=expect_reader, target=f"path:{name}", what=" ".join(argv)))
        before = {k: _sha(v) for k, v in keep.items()}
        rc, out, err = _cli(writer + ["--db", str(p)], timeout_s=120)
        stats.add(_judge(rc, out, err, expect=expect_writer, target=f"path:{name}", what="import-reference"))
        if expect_writer == "refuse":
            for k, v in keep.items():
                if _sha(v) != before[k]:
                    stats.add(Outcome("lost", f"path:{name}", "import-reference", f"{k} changed"))
        if after is not None:
            why = after(p, keep)
            if why:
                stats.add(Outcome("lost", f"path:{name}", "after", why))

    def fifo(f):
        p = f / "s.duckdb"
        os.mkfifo(p)
        return p, {}

    def chardev(f):
        p = f / "s.duckdb"
        try:
            os.mknod(p, stat.S_IFCHR | 0o600, os.makedev(1, 3))   # a /dev/null clone (root)
        except PermissionError:
            p.symlink_to("/dev/null")
        return p, {}

    def devnull_link(f):
        p = f / "s.duckdb"
        p.symlink_to("/dev/null")
        return p, {}

    def sock(f):
        p = f / "s.duckdb"
        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
        return p, {}

    def directory(f):
        p = f / "s.duckdb"
        p.mkdir()
        return p, {}

    def symlink(f):
        real = f / "real.duckdb"
        real.write_bytes(good.read_bytes())
        p = f / "link.duckdb"
        p.symlink_to(real)
        return p, {"target": real}

    def symlink_after(p, keep):
        if not p.is_symlink():
            return "the link was replaced by a file"
        if "reference" not in store.list_sources(keep["target"]):
            return "the target was not updated"
        return None

    def dangling(f):
        p = f / "link.duckdb"
        p.symlink_to(f / "nowhere" / "x.duckdb")
        return p, {}

    def loop(f):
        p = f / "a.duckdb"
        q = f / "b.duckdb"
        p.symlink_to(q)
        q.symlink_to(p)
        return p, {}

    def hardlink(f):
        a = f / "a.duckdb"
        a.write_bytes(good.read_bytes())
        b = f / "b.duckdb"
        os.link(a, b)
        return b, {"a": a}

    def readonly(f):
        p = f / "s.duckdb"
        p.write_bytes(good.read_bytes())
        p.chmod(0o444)
        return p, {"store": p}

    def longname(f):
        p = f / ("s" * 245 + ".duckdb")
        p.write_bytes(good.read_bytes())
        return p, {"store": p}

    def lock_fifo(f):
        p = f / "s.duckdb"
        p.write_bytes(good.read_bytes())
        os.mkfifo(store.lock_path(p))
        return p, {"store": p}

    def lock_symlink(f):
        p = f / "s.duckdb"
        p.write_bytes(good.read_bytes())
        os.symlink(f / "elsewhere", store.lock_path(p))
        return p, {"store": p}

    def lock_dir(f):
        p = f / "s.duckdb"
        p.write_bytes(good.read_bytes())
        store.lock_path(p).mkdir()
        return p, {"store": p}

    case("fifo", fifo, "refuse", "refuse")
    case("character device", chardev, "refuse", "refuse")
    case("link to /dev/null", devnull_link, "refuse", "refuse")
    case("socket", sock, "refuse", "refuse")
    case("directory", directory, "refuse", "refuse")
    case("symlink", symlink, "accept", "accept", symlink_after)
    case("dangling symlink", dangling, "refuse", "accept")
    case("symlink loop", loop, "refuse", "refuse")
    case("hard link", hardlink, "accept", "refuse")
    case("0444 store", readonly, "accept", "refuse")
    case("252-byte name", longname, "accept", "refuse")
    case("lock file a fifo", lock_fifo, "accept", "refuse")
    case("lock file a symlink", lock_symlink, "accept", "refuse")
    case("lock file a directory", lock_dir, "accept", "refuse")
    # a link and its target: one lock (the second writer is refused; the store does not split)
    folder = work / "path_two_writers"
    folder.mkdir()
    real = folder / "real.duckdb"
    real.write_bytes(good.read_bytes())
    link = folder / "link.duckdb"
    link.symlink_to(real)
    code = ("import sys, time; from exopareto import store\n"
            "with store.writer_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")
    for holder_path, writer_path in ((real, link), (link, real)):
        h = subprocess.Popen([PY, "-c", code, str(holder_path)], stdout=subprocess.PIPE, text=True)
        try:
            h.stdout.readline()
            before = _sha(real)
            rc, out, err = _cli(writer + ["--db", str(writer_path)], timeout_s=60)
            stats.add(_judge(rc, out, err, expect="refuse", target="path:link+target writers",
                             what=f"holder {holder_path.name}"))
            if _sha(real) != before:
                stats.add(Outcome("lost", "path:link+target writers", "second writer ran"))
        finally:
            h.kill()
            h.wait()


# --------------------------------------------------------------------------------------- 3 tamper
def _tamper(p: Path, how: str) -> None:
    import duckdb

    con = duckdb.connect(str(p))
    q = {
        "checksum row deleted": "DELETE FROM provenance WHERE source = 'reference' AND key = 'content_checksum'",
        "shared checksum deleted": "DELETE FROM schema_info WHERE key = 'shared_tables_checksum'",
        "rates halved": "UPDATE simulations SET metabolic_w_per_kg = metabolic_w_per_kg / 2 WHERE source = 'reference'",
        "one profile value": "UPDATE profiles SET hip_torque_nm = hip_torque_nm + 1 WHERE rowid = (SELECT min(rowid) FROM profiles)",
        "a row deleted": "DELETE FROM simulations WHERE sim_id = (SELECT max(sim_id) FROM simulations WHERE source='reference')",
        "body mass changed": "UPDATE trials SET body_mass_kg = body_mass_kg * 2",
        "checksum garbage": "UPDATE provenance SET value = '{not json' WHERE source = 'reference' AND key = 'content_checksum'",
        "view dropped": "DROP VIEW v_config_summary",
        "column added": "ALTER TABLE muscles ADD COLUMN evil INTEGER",
    }
    if how in q:
        con.execute(q[how]).fetchall()
    elif how in ("duckdb version changed", "halved + version changed"):
        if how.startswith("halved"):
            con.execute(q["rates halved"]).fetchall()
        (v,) = con.execute("SELECT value FROM provenance WHERE source = 'reference' AND key = 'content_checksum'").fetchone()
        rec = json.loads(v)
        rec["duckdb_version"] = "0.0.1"
        con.execute("UPDATE provenance SET value = ? WHERE source = 'reference' AND key = 'content_checksum'",
                    [json.dumps(rec)]).fetchall()
    elif how == "view replaced":
        sql = con.execute("SELECT sql FROM duckdb_views() WHERE view_name = 'v_simulations'").fetchone()[0]
        body = sql[sql.index(" AS ") + 4:].rstrip(";")
        con.execute("CREATE OR REPLACE VIEW v_simulations AS SELECT * REPLACE (metabolic_w_per_kg / 2 AS "
                    f"metabolic_w_per_kg) FROM ({body})").fetchall()
    con.close()


TAMPERS = ["checksum row deleted", "shared checksum deleted", "duckdb version changed", "halved + version changed",
           "rates halved", "one profile value", "a row deleted", "body mass changed", "checksum garbage",
           "view replaced", "view dropped", "column added"]


def cls_tamper(good: Path, work: Path, stats: Stats) -> None:
    from exopareto import store
    from exopareto.app.store_check import WARNING_MAX_CHARS, checksum_warning

    for i, how in enumerate(TAMPERS):
        p = work / f"tamper{i}" / "t.duckdb"
        p.parent.mkdir(parents=True)
        p.write_bytes(good.read_bytes())
        _tamper(p, how)
        t = f"tamper:{how}"
        rc, out, err = _cli(["db", "info", "--check", "--db", str(p)])
        stats.add(_judge(rc, out, err, expect="detect", target=t, what="db info --check"))
        for cmd in (["report", "--source", "reference", "--design", "mono:Cc"], ["reproduce", "--source", "reference"]):
            rc, out, err = _cli(cmd + ["--db", str(p)])
            if rc is None or "Traceback" in err:
                stats.add(_judge(rc, out, err, expect="detect", target=t, what=cmd[0]))
            else:
                warned = "not verified" in err or (rc == 2 and "error:" in err)
                stats.add(Outcome("refused" if warned else "silent", t, cmd[0] + " (warning)", err[:160]))
            rc, out, err = _cli(cmd + ["--db", str(p), "--strict"])
            stats.add(_judge(rc, out, err, expect="refuse", target=t, what=cmd[0] + " --strict"))
        w = checksum_warning(p)
        stats.add(Outcome("refused" if w and len(w) <= WARNING_MAX_CHARS else "silent", t, "app warning", str(w)[:160]))
        before = p.read_bytes()
        try:
            with store.atomic_store(p, "extra") as con:
                con.execute("INSERT INTO provenance VALUES ('extra', 'k', 'v')").fetchall()
            res = {c["source"]: c["status"] for c in store.verify_checksums(p)}
            if all(s == "ok" for s in res.values()) and how in ("view replaced", "view dropped", "column added"):
                stats.add(Outcome("accepted", t, "writer", "repaired: the schema's objects rebuilt from the DDL"))
            else:
                stats.add(Outcome("silent", t, "writer", f"carried without refusal: {res}"))
        except store.StoreError as exc:
            stats.add(Outcome("refused", t, "writer", str(exc)[:160]))
            if p.read_bytes() != before:
                stats.add(Outcome("lost", t, "writer", "refused but the store changed"))
        except Exception as exc:  # noqa: BLE001
            stats.add(Outcome("traceback", t, "writer", repr(exc)[:200]))
        # forced: carried as it is, never re-signed
        try:
            with store.atomic_store(p, "extra2", force=True) as con:
                con.execute("INSERT INTO provenance VALUES ('extra2', 'k', 'v')").fetchall()
            res = {c["source"]: c["status"] for c in store.verify_checksums(p)}
            bad = {k: v for k, v in res.items() if v != "ok"}
            if how in ("view replaced", "view dropped", "column added", "shared checksum deleted",
                       "body mass changed") or bad:
                stats.add(Outcome("accepted", t, "writer --force", f"still failing: {bad}" if bad else "repaired"))
            else:
                stats.add(Outcome("silent", t, "writer --force", f"re-signed: {res}"))
        except store.StoreError as exc:
            stats.add(Outcome("refused", t, "writer --force", str(exc)[:160]))
        except Exception as exc:  # noqa: BLE001
            stats.add(Outcome("traceback", t, "writer --force", repr(exc)[:200]))


# -------------------------------------------------------------------------------------- 4 signals
#: a signal's expected exit code (the shell's 128 + signal number)
EXPECTED_EXIT = {signal.SIGTERM: 143, signal.SIGINT: 130}
#: an exit later than this after the signal counts as a hang (issue 23: "promptly")
PROMPT_S = 2.0
#: a signal this early may reach the interpreter before it ran any of our code (the default
#: action kills it: exit -15, nothing done), s
EARLY_S = 0.5


def _phase(err: str) -> str:
    """Where a build was when it stopped, from its progress lines on stderr."""
    if "\nwrote " in "\n" + err or err.startswith("wrote "):
        return "after the write"
    prog = re.findall(r"\[(\d+)/(\d+) simulations\]", err)
    if not prog:
        return "start-up / data loading"
    done, total = map(int, prog[-1])
    return "solving" if done < total else "writing / finish"


def signal_run(argv, sig: int, delay_s: float, db: Path | None, stats: Stats, target: str,
               env: dict | None = None, *, program: list[str] | None = None,
               expected: tuple[int, ...] | None = None) -> Outcome:
    """Start ``solver ARGV``, send ``sig`` after ``delay_s``, judge what happened; stderr and the
    exit code of every run are kept in the outcome's detail.

    Expected: exit 128 + signal within :data:`PROMPT_S`, no traceback, one "terminated"/"interrupted"
    line, and ``db`` (when given) either byte-identical or — only when the command says the new
    version was already in place — a store that passes ``db info --check``. A signal that reached
    a process which had already exited is not counted (nothing to judge)."""
    before = _sha(db) if db is not None else None
    proc = subprocess.Popen([*(program or [PY, "-m", "exopareto.cli"]), *argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(delay_s)
    if proc.poll() is not None:
        out, err = proc.communicate()
        o = Outcome("accepted", target, f"{signal.Signals(sig).name} after {delay_s:.2f} s",
                    f"finished before the signal (exit {proc.returncode})")
        stats.add(o)
        return o
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        out, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
        o = Outcome("hang", target, f"{signal.Signals(sig).name} after {delay_s:.2f} s",
                    f"no exit within 30 s; stderr: {err.strip()[-300:]!r}")
        stats.add(o)
        return o
    dt = time.monotonic() - t0
    rc = proc.returncode
    phase = _phase(err + "\n" + out)
    what = f"{signal.Signals(sig).name} after {delay_s:.2f} s ({phase}; exit {rc} in {dt:.2f} s)"
    tail = err.strip()[-400:]
    expected = expected or (EXPECTED_EXIT[sig],)
    completed = rc == 0 and phase == "after the write"
    ours = str(Path(__file__).resolve().parents[1])
    if delay_s < EARLY_S and rc in (-sig, 1) and f'File "{ours}' not in err and "exopareto" not in out + err.replace(
            "__editable___exopareto", ""):
        # before Python ran any of the CLI's code (the interpreter's own start-up: site, runpy):
        # the default action — killed (-15), or Python's own KeyboardInterrupt in `site`
        o = Outcome("refused", target, what, "interpreter start-up, before any exopareto code: Python's default action")
    elif "Traceback (most recent call last)" in err:
        o = Outcome("traceback", target, what, tail)
    elif completed and dt < PROMPT_S:
        # the signal landed as the process was leaving (after its last line): the command had
        # finished, its result is complete (checked below) — nothing a signal could still stop
        o = Outcome("accepted", target, what, "completed as the signal arrived")
    elif dt > PROMPT_S:
        o = Outcome("hang", target, what, f"slow exit: {tail}")
    elif rc not in expected:
        o = Outcome("silent", target, what, f"expected exit {' or '.join(map(str, expected))}: {tail!r}")
    elif rc > 0 and not any(w in err for w in ("terminated (", "interrupted")):
        o = Outcome("silent", target, what, f"no termination message: {tail!r}")
    else:
        o = Outcome("refused", target, what, (err.strip().splitlines() or [f"killed by {signal.Signals(sig).name}"])[-1][:200])
    stats.add(o)
    if db is not None:
        after = _sha(db)
        if after != before:
            written = "was already written" in err or completed
            ok = False
            if written and after is not None:
                rc2, _, _ = _cli(["db", "info", "--db", str(db), "--check"], timeout_s=60)
                ok = rc2 == 0
            if not ok:
                stats.add(Outcome("lost", target, what, "store changed" + ("" if written else " but the command said nothing was written")))
        left = sorted(f.name for f in db.parent.iterdir() if f.name != db.name)
        if left:
            stats.add(Outcome("lost", target, what, f"left behind: {left}"))
    return o


def _build_time(argv, folder: Path, good: Path) -> float:
    """Wall time of one unsignalled run of ``solver ARGV`` on a copy of ``good`` (seconds)."""
    p = folder / "timing" / "prev.duckdb"
    p.parent.mkdir(parents=True)
    p.write_bytes(good.read_bytes())
    t0 = time.monotonic()
    subprocess.run([PY, "-m", "exopareto.cli", *[str(p) if a == "{db}" else a for a in argv]],
                   capture_output=True, timeout=600)
    return time.monotonic() - t0


def cls_signals(good: Path, work: Path, data_dir: Path, stats: Stats, n_builds: int, n_startup: int, seed: int) -> None:
    """SIGTERM (and SIGINT) at random moments of `build-db` — start-up, data loading, solving,
    writing, the finish — spread uniformly over a build's measured wall time; SIGTERM during
    `import-reference` and during the start-up of `db info --check`."""
    import random

    rng = random.Random(seed)
    small = ["--subjects", "05", "--conditions", "noload", "--frames", "100", "--jobs", "2"]
    build = ["build-db", "--db", "{db}", "--data", str(data_dir)] + small
    t_build = _build_time(build, work / "sig", good)
    n_int = max(2, n_builds // 4)
    for i in range(n_builds + n_int):
        sig = signal.SIGTERM if i < n_builds else signal.SIGINT
        p = work / f"sig{i}" / "prev.duckdb"
        p.parent.mkdir(parents=True)
        p.write_bytes(good.read_bytes())
        # uniform over the build's wall time (start-up, data loading, solving, writing, finish);
        # the estimate follows the machine's load: a build that finished first shortens it
        delay = rng.uniform(0.02, t_build + 0.2)
        o = signal_run([str(p) if a == "{db}" else a for a in build], sig, delay, p, stats,
                       f"signals:{signal.Signals(sig).name} build-db")
        if "finished before the signal" in o.detail:
            t_build = max(1.0, 0.5 * (t_build + delay))
    ref = ["import-reference", "--db", "{db}", "--data", str(data_dir), "--no-cross-check"]
    t_ref = _build_time(ref, work / "sigref", good)
    for i in range(max(2, n_builds // 4)):
        p = work / f"sigref{i}" / "prev.duckdb"
        p.parent.mkdir(parents=True)
        p.write_bytes(good.read_bytes())
        signal_run([str(p) if a == "{db}" else a for a in ref], signal.SIGTERM, rng.uniform(0.05, t_ref + 0.3), p,
                   stats, "signals:SIGTERM import-reference")
    for i in range(n_startup):
        signal_run(["db", "info", "--db", str(good), "--check"], signal.SIGTERM, rng.uniform(0.02, 1.5), None, stats,
                   "signals:SIGTERM start-up")
    # the app's start-up (--snapshot: loads the store, renders the first screen headless, exits):
    # a reader — SIGTERM keeps its default action (killed, nothing to undo) or 143; Ctrl-C is 130
    app = [str(Path(PY).with_name("exopareto"))] if Path(PY).with_name("exopareto").exists() else [
        PY, "-m", "exopareto.app"]
    for i in range(n_startup):
        sig = signal.SIGTERM if i % 2 == 0 else signal.SIGINT
        signal_run(["--db", str(good), "--snapshot", str(work / f"app{i}.svg")], sig, rng.uniform(0.02, 3.0), None,
                   stats, f"signals:{signal.Signals(sig).name} app start-up", program=app,
                   expected=(-15, 143) if sig == signal.SIGTERM else (130,))


# ----------------------------------------------------------------------------------------- 4 dask
def _listener(mode: str) -> tuple[str, socket.socket]:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(16)
    conns = []

    def run():
        while True:
            try:
                c, _ = s.accept()
            except OSError:
                return
            conns.append(c)
            if mode == "garbage":
                with contextlib.suppress(OSError):
                    c.sendall(b"HTTP/1.0 200 OK\r\n\r\n" + bytes(range(256)) * 16)
            elif mode == "close":
                c.close()

    threading.Thread(target=run, daemon=True).start()
    return f"127.0.0.1:{s.getsockname()[1]}", s


#: a refused scheduler address must be refused within this, s (the probe's deadline is
#: solver/cluster.py CONNECT_TIMEOUT_S = 10 s, plus the command's start-up)
CONNECT_BOUND_S = 20.0


def cls_dask(good: Path, work: Path, data_dir: Path, stats: Stats, killed_worker: bool) -> None:
    silent, s1 = _listener("silent")
    garbage, s2 = _listener("garbage")
    closer, s3 = _listener("close")
    addrs = {"silent listener": f"tcp://{silent}", "garbage listener": f"tcp://{garbage}",
             "closes at once": f"tcp://{closer}", "closed port": "tcp://127.0.0.1:1",
             "ucx://": "ucx://127.0.0.1:8786", "tls:// without certificates": f"tls://{silent}",
             "no scheme": "127.0.0.1:8786", "http://": "http://127.0.0.1:8786", "empty": "",
             "tcp:// only": "tcp://", "port 99999": "tcp://127.0.0.1:99999", "garbage text": "\x00\x01 not/an:addr",
             "ipv6 loopback closed": "tcp://[::1]:1", "ws:// silent": f"ws://{silent}",
             "inproc://": "inproc://nothing/1/2"}
    for name, addr in addrs.items():
        p = work / f"dask_{abs(hash(name))}" / "s.duckdb"
        p.parent.mkdir(parents=True)
        p.write_bytes(good.read_bytes())
        before = _sha(p)
        t0 = time.monotonic()
        rc, out, err = _cli(["build-db", "--db", str(p), "--data", str(data_dir), "--executor", "dask",
                             "--scheduler", addr, "--subjects", "05", "--conditions", "noload", "--frames", "100"],
                            timeout_s=60)
        dt = time.monotonic() - t0
        o = _judge(rc, out, err, expect="refuse", target="dask:" + name, what=f"{dt:.1f} s")
        if o.kind == "refused" and dt > CONNECT_BOUND_S:
            o = Outcome("hang", o.target, o.mutation, f"refused only after {dt:.0f} s: {o.detail}")
        stats.add(o)
        if _sha(p) != before:
            stats.add(Outcome("lost", "dask:" + name, "build-db"))
        from exopareto import store

        if store.is_being_rebuilt(p):
            stats.add(Outcome("hang", "dask:" + name, "writer lock still held after the build ended"))
    for s in (s1, s2, s3):
        s.close()
    if killed_worker:
        dask_killed(good, work, data_dir, stats)


@contextlib.contextmanager
def dask_cluster(work: Path, n_workers: int, *, nanny: bool = False):
    """A real Dask scheduler + ``n_workers`` single-thread workers on loopback, as processes
    (``python -m distributed.cli.dask_scheduler`` / ``dask_worker``); yields (address, scheduler
    process, worker processes) once every worker has registered; everything is killed at the end."""
    sched_file = work / f"sched-{time.monotonic_ns()}.json"
    sched = subprocess.Popen([PY, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", "0",
                              "--no-dashboard", "--scheduler-file", str(sched_file)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    workers: list[subprocess.Popen] = []
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        addr = json.loads(sched_file.read_text())["address"]
        for _ in range(n_workers):
            workers.append(start_worker(addr, nanny=nanny))
        if n_workers:
            from distributed import Client

            with Client(addr, timeout=30) as c:
                c.wait_for_workers(n_workers, timeout=120)
        yield addr, sched, workers
    finally:
        for pr in workers + [sched]:
            if pr.poll() is None:
                pr.kill()
            pr.wait()


def start_worker(addr: str, *, nanny: bool = False) -> subprocess.Popen:
    return subprocess.Popen([PY, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1", "--nworkers", "1",
                             "--nanny" if nanny else "--no-nanny", "--no-dashboard"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _worker_pids(proc: subprocess.Popen) -> list[int]:
    """The worker process itself, and with a nanny the worker it runs (its children)."""
    out = [proc.pid]
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == proc.pid:
                    out.append(int(d.name))
            except (OSError, IndexError, ValueError):
                continue
    return out


#: the build of the Dask scenarios: 2 subjects × both conditions (12 trials, 12 work units), so a
#: kill after the first finished unit lands with most of the build still to run
DASK_BUILD = ["--subjects", "05,07", "--frames", "100"]
#: how long the scenarios' builds wait for a worker before giving up ($EXOPARETO_DASK_NO_WORKER_S)
DASK_NO_WORKER_S = 15.0


def dask_scenario(name: str, good: Path, work: Path, data_dir: Path, stats: Stats, n_workers: int, action,
                  *, nanny: bool = False, expect: str = "either", at_start: bool = False) -> Outcome:
    """A `build-db --executor dask` on a real loopback cluster, ``action(scheduler, workers, addr)``
    done once the first work unit has finished (mid-build). Expected: the build completes (the
    killed worker's tasks ran again elsewhere; the new store passes ``db info --check``) or fails
    with one error line — within bounded time, no traceback, the previous store byte-identical,
    the writer lock released, no file left behind. ``expect``: 'complete', 'refuse' or 'either'."""
    from exopareto import store

    target = "dask:" + name
    folder = work / ("dask_" + re.sub(r"\W+", "_", name))
    folder.mkdir(parents=True)
    p = folder / "s.duckdb"
    p.write_bytes(good.read_bytes())
    before = _sha(p)
    with dask_cluster(folder, n_workers, nanny=nanny) as (addr, sched, workers):
        env = dict(os.environ, EXOPARETO_DASK_NO_WORKER_S=str(DASK_NO_WORKER_S))
        proc = subprocess.Popen([PY, "-m", "exopareto.cli", "build-db", "--db", str(p), "--data", str(data_dir),
                                 "--executor", "dask", "--scheduler", addr] + DASK_BUILD,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        err_lines: list[str] = []
        first = threading.Event()

        def read_err():
            for line in proc.stderr:
                err_lines.append(line)
                m = re.search(r"\[(\d+)/(\d+) simulations\]", line)
                if m and 0 < int(m.group(1)) < int(m.group(2)):
                    first.set()
            first.set()

        reader = threading.Thread(target=read_err, daemon=True)
        reader.start()
        if not at_start:
            first.wait(180)
        done_before = proc.poll() is not None
        t0 = time.monotonic()
        if not done_before:
            action(sched, workers, addr)
        try:
            out = proc.stdout.read() if proc.wait(timeout=DASK_NO_WORKER_S + 120) is not None else ""
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            out = ""
        reader.join(10)
        dt = time.monotonic() - t0
        err = "".join(err_lines)
        rc = proc.returncode
    what = f"exit {rc} {dt:.1f} s after the action"
    errors = [ln for ln in err.splitlines() if ln.startswith("error:")]
    if done_before:
        o = Outcome("accepted", target, what, "the build finished before the action (not a test of it)")
    elif rc is None or rc == -9:
        o = Outcome("hang", target, what, f"no exit within {DASK_NO_WORKER_S + 120:.0f} s")
    elif "Traceback (most recent call last)" in err:
        o = Outcome("traceback", target, what, err.strip()[-400:])
    elif rc == 0 and expect in ("complete", "either"):
        rc2, _, _ = _cli(["db", "info", "--db", str(p), "--check"], timeout_s=60)
        o = (Outcome("accepted", target, what, "completed: " + out.strip().splitlines()[-1][:160]) if rc2 == 0
             else Outcome("lost", target, what, "completed but the new store fails db info --check"))
    elif rc == 2 and len(errors) == 1 and expect in ("refuse", "either"):
        o = Outcome("refused", target, what, errors[0][:220])
        if _sha(p) != before:
            stats.add(Outcome("lost", target, what, "store changed by a failed build"))
    else:
        o = Outcome("silent", target, what, f"expected {expect}: {err.strip()[-300:]!r}")
    stats.add(o)
    if store.is_being_rebuilt(p):
        stats.add(Outcome("hang", target, what, "writer lock still held after the build ended"))
    left = sorted(f.name for f in p.parent.iterdir() if f.name != p.name and not f.name.startswith("sched-"))
    if left:
        stats.add(Outcome("lost", target, what, f"left behind: {left}"))
    return o


def _kill_worker(index: int, *, under_nanny: bool = False):
    def act(sched, workers, addr):
        pids = _worker_pids(workers[index])
        for pid in (pids[1:] if under_nanny else reversed(pids)):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
    return act


def _kill_and_replace(sched, workers, addr):
    _kill_worker(0)(sched, workers, addr)
    time.sleep(2.0)
    workers.append(start_worker(addr))


def _kill_scheduler(sched, workers, addr):
    sched.kill()


def _stop_scheduler(sched, workers, addr):
    """The scheduler's process is stopped: its socket stays open, nothing answers (SIGKILLed at the end)."""
    os.kill(sched.pid, signal.SIGSTOP)


def dask_killed(good: Path, work: Path, data_dir: Path, stats: Stats) -> None:
    """Killed workers and schedulers mid-build (SIGKILL, after the first work unit finished)."""
    dask_scenario("the only worker killed (SIGKILL), none left", good, work, data_dir, stats, 1, _kill_worker(0),
                  expect="refuse")
    dask_scenario("1 of 2 workers killed (SIGKILL)", good, work, data_dir, stats, 2, _kill_worker(0),
                  expect="complete")
    dask_scenario("the only worker killed, a new one joins 2 s later", good, work, data_dir, stats, 1,
                  _kill_and_replace, expect="complete")
    dask_scenario("a nanny's worker killed (the nanny restarts it)", good, work, data_dir, stats, 1,
                  _kill_worker(0, under_nanny=True), nanny=True, expect="complete")
    dask_scenario("the scheduler killed (SIGKILL)", good, work, data_dir, stats, 1, _kill_scheduler, expect="refuse")
    dask_scenario("the scheduler stops answering (SIGSTOP)", good, work, data_dir, stats, 1, _stop_scheduler,
                  expect="refuse")
    dask_scenario("a cluster without any worker", good, work, data_dir, stats, 0, lambda *a: None, expect="refuse",
                  at_start=True)


# -------------------------------------------------------------------------------------- 5 numbers
def cls_numbers(good: Path, work: Path, stats: Stats) -> None:
    from exopareto.calculator.parameters import PARAMETERS
    from exopareto.cli import main

    def inproc(argv) -> tuple[int, str, str]:
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # noqa: BLE001
            return 99, out.getvalue(), f"Traceback (most recent call last)\n{exc!r}"
        return rc, out.getvalue(), err.getvalue()

    bad_values = ["1e308", "-1e308", "1e400", "34.18672_386936925", "٣٤", "nan", "inf", "1e-320", "0x10", "1e30"]
    base = ["report", "--db", str(good), "--source", "exopareto", "--design", "mono:Cc"]
    for p in PARAMETERS.values():
        if p.kind == "choice":
            continue
        for v in bad_values:
            if v == "1e-320" and (p.minimum or 0) <= 1e-320 and not p.exclusive_minimum:
                continue   # a tiny positive value is inside [0, max]: not bad input
            argv = base + ["--set", f"{p.name}={v}"]
            rc, out, err = inproc(argv)
            stats.add(_judge(rc, out, err, expect="refuse", target="numbers:--set", what=f"{p.name}={v}"))
    for flag in ("--thigh-length", "--motor-torque", "--rotor-inertia", "--motor-mass", "--ratio-hip", "--eta"):
        for v in ("1e308", "1_0", "٣"):
            rc, out, err = inproc(base + [flag, v])
            stats.add(_judge(rc, out, err, expect="refuse", target="numbers:report flag", what=f"{flag} {v}"))
    limits = ["1:1e300:1e-300", "1e308", "", " ", "35.000001,35.000002:", "35.0000001,35.0000002", "4_0", "٣٤",
              "30:70:0", "70:30:2", "30:70", "-5,30", "0", "nan", "inf", "1e-300", "30:70:1e-9", "30,,40,x"]
    for spec in limits:
        rc, out, err = inproc(["build-db", "--db", str(work / "never.duckdb"), "--limits", spec])
        stats.add(_judge(rc, out, err, expect="refuse", target="numbers:--limits", what=repr(spec)))
    from exopareto.solver.grid import label_for, parse_limits

    vals = parse_limits("35.000001,35.000002")
    labels = {label_for(h, k) for h in vals for k in vals}
    stats.add(Outcome("accepted" if len(labels) == 4 else "silent", "numbers:labels", "35.000001,35.000002",
                      f"{len(labels)} labels for 4 designs"))
    for argv in (["run", "--device", "none", "--hip", "40", "--knee", "40", "--subject", "05"],
                 ["run", "--device", "mono", "--hip", "4_0", "--knee", "30", "--subject", "05"],
                 ["run", "--device", "mono", "--hip", "1e308", "--knee", "30", "--subject", "05"],
                 ["run", "--device", "mono", "--hip", "40", "--knee", "40", "--subject", "05", "--frames", "1_00"],
                 ["run", "--device", "mono", "--hip", "40", "--knee", "40", "--subject", "05", "--fopt", "1e308"],
                 ["run", "--device", "mono", "--hip", "40", "--knee", "40", "--subject", "05", "--specific-tension", "1e308"],
                 ["run", "--device", "mono", "--hip", "40", "--knee", "40", "--subject", "05", "--ropt", "1e-320"]):
        rc, out, err = inproc(argv)
        stats.add(_judge(rc, out, err, expect="refuse", target="numbers:run", what=" ".join(argv[1:])))
    for argv in (["run", "--kinematics", "k.mot", "--moments", "m.sto", "--device", "mono", "--start-s", "1e308"],
                 ["run", "--kinematics", "k.mot", "--moments", "m.sto", "--device", "mono", "--mass-kg", "٧٠"]):
        rc, out, err = inproc(argv)
        stats.add(_judge(rc, out, err, expect="refuse", target="numbers:run files", what=" ".join(argv[5:])))


# ----------------------------------------------------------------------------------------- 6 osim
def cls_osim(work: Path, osim: Path, stats: Stats) -> None:
    if not osim.is_file():
        return
    base = osim.read_text()

    def sub(tag, value, every=False):
        return re.sub(rf"<{tag}>[^<]*</{tag}>", f"<{tag}>{value}</{tag}>", base, count=0 if every else 1)

    cases = {
        "F_max 1e30 N": sub("max_isometric_force", "1e30"), "F_max 0": sub("max_isometric_force", "0"),
        "F_max -5": sub("max_isometric_force", "-5"), "F_max all 1e6": sub("max_isometric_force", "1e6", True),
        "l_opt 100 m": sub("optimal_fiber_length", "100"), "l_opt 1e-12 m": sub("optimal_fiber_length", "1e-12"),
        "l_opt 0": sub("optimal_fiber_length", "0"), "l_ts -1 m": sub("tendon_slack_length", "-1"),
        "l_ts 0": sub("tendon_slack_length", "0"), "l_ts 100 m": sub("tendon_slack_length", "100"),
        "one body 1e6 kg": sub("mass", "1e6"),
        "every body x1e6": re.sub(r"<mass>([^<]*)</mass>", lambda m: f"<mass>{float(m.group(1)) * 1e6!r}</mass>", base),
        "body mass -1": sub("mass", "-1"),
        "muscles named alike": re.sub(r'<Millard2012EquilibriumMuscle name="[^"]+"',
                                      '<Millard2012EquilibriumMuscle name="same"', base),
    }
    for name, text in cases.items():
        p = work / f"osim_{abs(hash(name))}.osim"
        p.write_text(text)
        rc, out, err = _cli(["model", "info", "--model", str(p), "--json"], timeout_s=240)
        stats.add(_judge(rc, out, err, expect="refuse", target="osim:" + name, what="model info"))
    p = work / "osim_mesh.osim"
    p.write_text(base.replace("<mesh_file>sacrum.vtp</mesh_file>", "<mesh_file>sacrum.xyz</mesh_file>", 1))
    rc, out, err = _cli(["model", "info", "--model", str(p), "--json"], timeout_s=240, process=True)
    o = _judge(rc, out, err, expect="accept", target="osim:unsupported mesh extension", what="model info --json")
    if o.kind == "accepted":
        try:
            json.loads(out)
        except ValueError:
            o = Outcome("silent", o.target, o.mutation, "stdout is not valid JSON")
    stats.add(o)
    p = work / "osim_good.osim"
    p.write_text(base)
    rc, out, err = _cli(["model", "info", "--model", str(p), "--json"], timeout_s=240)
    stats.add(_judge(rc, out, err, expect="accept", target="osim:the shipped model", what="model info --json"))


# ------------------------------------------------------------------------------------------ 7 app
def cls_app(good: Path, work: Path, stats: Stats) -> None:
    """The app's store checks while a writer holds the lock and after the store is replaced."""
    import asyncio

    from exopareto import store
    from exopareto.app.app import ExoParetoApp, MainScreen
    from exopareto.app.store_check import check_store
    from synthetic_store import build_synthetic_store

    p = work / "app" / "s.duckdb"
    p.parent.mkdir(parents=True)
    p.write_bytes(good.read_bytes())
    code = ("import sys, time; from exopareto import store\n"
            "with store.writer_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")
    h = subprocess.Popen([PY, "-c", code, str(p)], stdout=subprocess.PIPE, text=True)
    try:
        h.stdout.readline()
        prob = check_store(p)
        stats.add(Outcome("accepted" if prob is None else "silent", "app:writer holds the lock",
                          "previous version readable", "" if prob is None else prob.title))
    finally:
        h.kill()
        h.wait()

    async def replaced() -> Outcome:
        app = ExoParetoApp(p)
        app.WATCH_S = 0.2
        async with app.run_test(size=(180, 52)) as pilot:
            for _ in range(50):
                await pilot.pause(0.1)
                if isinstance(app.screen, MainScreen):
                    break
            first = app.main
            build_synthetic_store(p, conditions=("noload",))       # a writer replaces the store
            for _ in range(60):
                await pilot.pause(0.1)
                if app.main is not None and app.main is not first:
                    break
            ok = app.main is not first and set(app.main.grid.conditions) == {"noload"} and \
                any("replaced" in n for n in app.store_notices)
            await pilot.press("q")
        return Outcome("accepted" if ok else "silent", "app:store replaced while open", "reload + notice")

    try:
        stats.add(asyncio.run(replaced()))
    except Exception as exc:  # noqa: BLE001
        stats.add(Outcome("traceback", "app:store replaced while open", "run_test", repr(exc)[:200]))
    with contextlib.suppress(Exception):
        shutil.rmtree(p.parent)
    _ = store
