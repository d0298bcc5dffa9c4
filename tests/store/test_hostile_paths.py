"""Issue 23, classes 1 and 2: hostile stores and odd paths.

SYNTHETIC stores (tests/synthetic_store.py) with hostile names added; every case checks that
nothing the attacker asked for happened and that nothing stored was lost.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest

from exopareto import store
from exopareto.app.store_check import check_store, checksum_warning
from exopareto.store import StoreError

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_store import build_synthetic_store  # noqa: E402


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    return build_synthetic_store(tmp_path_factory.mktemp("good") / "good.duckdb")


def _copy(good: Path, p: Path) -> Path:
    p.write_bytes(good.read_bytes())
    return p


def _write(p: Path, **kw) -> None:
    with store.atomic_store(p, "extra", **kw) as con:
        con.execute("INSERT INTO provenance VALUES ('extra', 'note', 'x')").fetchall()


def _evil_store(good: Path, folder: Path) -> tuple[Path, Path]:
    target = folder / "pwned.csv"
    p = _copy(good, folder / "evil.duckdb")
    evil = f"x\" ; COPY (SELECT 42) TO '{target}'; SELECT count(*) FROM \"x"
    con = duckdb.connect(str(p))
    con.execute("CREATE TABLE x (a INTEGER)").fetchall()
    con.execute(f"CREATE TABLE {store.sql.ident(evil)} (a INTEGER)").fetchall()
    con.execute('CREATE TABLE "my""table" (a INTEGER)').fetchall()
    con.execute('INSERT INTO "my""table" VALUES (7)').fetchall()
    con.execute('CREATE VIEW "my""view" AS SELECT a * 2 AS b FROM "my""table"').fetchall()
    con.close()
    return p, target


def test_sql_in_table_names_is_never_executed(tmp_path, good):
    p, target = _evil_store(good, tmp_path)
    assert check_store(p) is None and checksum_warning(p) is None   # my"table is no damage
    st = store.inspect_store(p, deep=True)
    assert st.kind == "ok" and st.user_tables['my"table'] == 1
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "db", "info", "--db", str(p), "--check"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    _write(p)                                      # a writer carries every table over
    assert not target.exists()
    con = duckdb.connect(str(p), read_only=True)
    assert con.execute('SELECT * FROM "my""view"').fetchall() == [(14,)]
    assert len(con.execute("SELECT * FROM duckdb_tables() WHERE table_name LIKE 'x%'").fetchall()) == 2
    con.close()


def test_a_view_definition_is_executed_only_as_one_create_statement(tmp_path, good):
    from exopareto.store.sql import single_create

    con = duckdb.connect()
    assert single_create(con, 'CREATE VIEW "v" AS SELECT 1;', "VIEW", "v")
    assert single_create(con, "CREATE VIEW v AS SELECT 1; COPY (SELECT 1) TO '/tmp/x'", "VIEW", "v") is None
    assert single_create(con, "CREATE VIEW w AS SELECT 1", "VIEW", "v") is None
    assert single_create(con, "DROP TABLE t", "TABLE", "t") is None
    assert single_create(con, 'CREATE UNIQUE INDEX "i" ON t(a);', "INDEX", "i")


@pytest.mark.parametrize("kind", ["fifo", "chardev", "socket"])
def test_non_regular_files_are_refused_without_blocking(tmp_path, good, kind):
    p = tmp_path / "odd.duckdb"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "chardev":
        p.symlink_to("/dev/null")                 # a character device behind a link
    else:
        import socket

        s = socket.socket(socket.AF_UNIX)
        s.bind(str(p))
    t0 = time.monotonic()
    st = store.inspect_store(p)
    assert st.kind == "not_regular", st
    for force in (False, True):
        with pytest.raises(StoreError, match="not a regular file"):
            _write(p, force=force)
    with pytest.raises(StoreError, match="not a regular file"):
        store.open_read_only(p)
    assert check_store(p).kind == "unreadable"
    assert time.monotonic() - t0 < 30
    if kind == "chardev":
        assert p.is_symlink() and os.path.realpath(p) == "/dev/null"
        assert Path("/dev/null").is_char_device()
    elif kind == "fifo":
        import stat

        assert stat.S_ISFIFO(os.stat(p).st_mode)


def test_a_fifo_as_the_store_hangs_no_command(tmp_path):
    p = tmp_path / "pipe.duckdb"
    os.mkfifo(p)
    for argv in (["db", "info", "--check"], ["report"], ["import-reference", "--no-cross-check"]):
        r = subprocess.run([sys.executable, "-m", "exopareto.cli", *argv, "--db", str(p)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "not a regular file" in r.stderr, (argv, r.stderr)
        assert "Traceback" not in r.stderr


def test_a_planted_fifo_or_link_as_the_lock_file_is_refused(tmp_path, good):
    p = _copy(good, tmp_path / "s.duckdb")
    os.mkfifo(store.lock_path(p))
    assert store.lock_holder_pid(p) is None
    with pytest.raises(StoreError, match="not a regular file"):
        _write(p)
    os.unlink(store.lock_path(p))
    os.symlink(tmp_path / "elsewhere", store.lock_path(p))
    with pytest.raises(StoreError, match="symbolic link"):
        _write(p)
    assert not (tmp_path / "elsewhere").exists()


def test_writing_through_a_symlink_updates_the_target_and_keeps_the_link(tmp_path, good):
    (tmp_path / "real").mkdir()
    real = _copy(good, tmp_path / "real" / "store.duckdb")
    link = tmp_path / "link.duckdb"
    link.symlink_to(real)
    assert store.lock_path(link) == store.lock_path(real)
    _write(link)
    assert link.is_symlink() and os.readlink(link) == str(real)
    assert sorted(store.store_info(real)["provenance"]) == ["exopareto", "extra"]
    assert not list(tmp_path.glob(".link.duckdb.tmp-*"))


def test_a_link_and_its_target_share_one_writer_lock(tmp_path, good):
    real = _copy(good, tmp_path / "store.duckdb")
    link = tmp_path / "alias.duckdb"
    link.symlink_to(real)
    code = ("import sys, time; from exopareto import store\n"
            "with store.writer_lock(sys.argv[1]):\n    print('held', flush=True); time.sleep(30)\n")
    holder = subprocess.Popen([sys.executable, "-c", code, str(real)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert store.is_being_rebuilt(link)
        with pytest.raises(store.StoreBusyError):
            _write(link)
    finally:
        holder.kill()
        holder.wait()
    assert store.list_sources(real) == ["exopareto"]


def test_hard_links_are_refused_by_writers(tmp_path, good):
    a = _copy(good, tmp_path / "a.duckdb")
    b = tmp_path / "b.duckdb"
    os.link(a, b)
    for p in (a, b):
        with pytest.raises(StoreError, match="2 hard links"):
            _write(p)
    assert os.path.samefile(a, b) and store.list_sources(b) == ["exopareto"]


def test_a_write_protected_store_needs_force(tmp_path, good):
    p = _copy(good, tmp_path / "ro.duckdb")
    p.chmod(0o444)
    with pytest.raises(StoreError, match="write-protected"):
        _write(p)
    _write(p, force=True)
    assert sorted(store.store_info(p)["provenance"]) == ["exopareto", "extra"]


def test_a_store_name_too_long_for_its_siblings_is_refused_clearly(tmp_path, good):
    p = tmp_path / ("s" * 245 + ".duckdb")        # 252 bytes: <name>.lock and .<name>.tmp-… do not fit
    with pytest.raises(StoreError, match="file name is 252 bytes"):
        _write(p)
    assert not p.exists()


def test_a_store_name_longer_than_the_file_system_allows_is_a_name_problem_not_a_damaged_file(tmp_path):
    """A 256-byte name cannot exist (stat: ENAMETOOLONG): the writer said "cannot be read … add
    --force to … destroy a file of 0 bytes"; it is the name, refused even with --force."""
    p = tmp_path / ("s" * 249 + ".duckdb")
    assert store.inspect_store(p).kind == "bad_name"
    for force in (False, True):
        with pytest.raises(StoreError, match="file name is 256 bytes") as e:
            _write(p, force=force)
        assert "0 bytes" not in str(e.value) and "cannot be read" not in str(e.value)


def test_a_file_size_limit_blames_the_new_file_not_the_old_store(tmp_path, good):
    """Issue 23 item 8: under RLIMIT_FSIZE the writer says it could not write the new version
    (naming the store), never that the previous store is damaged; the store is unchanged."""
    p = _copy(good, tmp_path / "s.duckdb")
    before = p.read_bytes()
    code = ("import resource, signal, sys\n"
            "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (200_000, 200_000))\n"
            "from exopareto import store\n"
            "try:\n"
            "    with store.atomic_store(sys.argv[1], 'extra') as con:\n"
            "        con.execute(\"INSERT INTO provenance VALUES ('extra', 'k', 'v')\").fetchall()\n"
            "except store.StoreError as exc:\n"
            "    print('REFUSED', exc)\n")
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True, timeout=120)
    assert "REFUSED" in r.stdout and "Traceback" not in r.stderr, (r.stdout, r.stderr)
    assert "damaged" not in r.stdout and str(p) in r.stdout and "unchanged" in r.stdout, r.stdout
    assert p.read_bytes() == before
    assert not list(tmp_path.glob(".s.duckdb.tmp-*")) and not store.lock_path(p).exists()


def test_toe_off_far_outside_the_files_is_refused(tmp_path):
    """Issue 23 item 8: a toe-off 48 s past the cycle was wrapped into it silently."""
    import math

    from exopareto.datasets import bonab2021, opensim
    from exopareto.datasets.errors import DataError

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    import fuzzing

    data = Path(__file__).resolve().parents[2].parent / "shared" / "datasets" / "bonab2021"
    if not data.is_dir():
        pytest.skip(f"needs the study data at {data}")
    t = bonab2021.load_trials(data, n_frames=200)[0]
    ik, idf = fuzzing.write_real_opensim(t, tmp_path / "os")
    dur = t.cycle_duration_s
    kw = dict(start_s=dur, end_s=2 * dur, subject_id="lab", trial=1, condition=t.condition,
              body_mass_kg=t.body_mass_kg, n_frames=200)
    ok = opensim.trial_from_opensim(ik, idf, toe_off_s=dur * (1 + t.toe_off_pct / 100), **kw)
    assert math.isclose(ok.toe_off_pct, t.toe_off_pct, abs_tol=0.5)
    with pytest.raises(DataError, match="more than one cycle away"):
        opensim.trial_from_opensim(ik, idf, toe_off_s=dur * (1 + t.toe_off_pct / 100) + 48.0, **kw)
