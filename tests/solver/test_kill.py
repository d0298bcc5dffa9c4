"""`solver build-db` killed (SIGKILL, SIGTERM) during the solve and the write, and a concurrent
writer (issue 10): the previous store stays byte-identical, no worker outlives the build, no
file is left behind (a killed build's temporary file is removed by the next writer).

Real data, small grid: one subject, one condition, 100 frames, 2 workers (``--subjects 05
--conditions noload --frames 100 --jobs 2``). The previous store is SYNTHETIC
(tests/synthetic_store.py).
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from synthetic_store import build_synthetic_store

SMALL = ["--subjects", "05", "--conditions", "noload", "--frames", "100", "--jobs", "2"]


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def _start_build(db: Path, data_dir: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "exopareto.cli", "build-db", "--db", str(db),
                             "--data", str(data_dir)] + SMALL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(cond, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.01)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture()
def previous(tmp_path) -> Path:
    return build_synthetic_store(tmp_path / "prev.duckdb", extra_sources=("reference",))


def _leftovers(db: Path) -> list[str]:
    return sorted(f.name for f in db.parent.iterdir() if f.name != db.name)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_during_the_solve(previous, data_dir, sig):
    before = _sha(previous)
    proc = _start_build(previous, data_dir)
    workers = _wait_for(lambda: len(_children(proc.pid)) >= 2 and _children(proc.pid), 60, "two workers")
    _wait_for(lambda: (Path(str(previous) + ".lock")).exists(), 30, "the writer lock")
    proc.send_signal(sig)
    rc = proc.wait(30)
    err = proc.stderr.read()
    _wait_for(lambda: not any(_alive(w) for w in workers), 10, f"workers {workers} to die")
    assert _sha(previous) == before
    if sig == signal.SIGTERM:   # like Ctrl-C: one line, exit 143, everything cleaned up
        assert rc == 143 and "terminated" in err and "Traceback" not in err, err
        assert _leftovers(previous) == []
    else:
        assert rc == -signal.SIGKILL
        _dead_build_files_removed_by_the_next_writer(previous, proc.pid, data_dir)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_killed_during_the_write(previous, data_dir, sig):
    before = _sha(previous)
    proc = _start_build(previous, data_dir)
    tmp = previous.with_name(f".{previous.name}.tmp-{proc.pid}")
    _wait_for(tmp.exists, 120, "the temporary store")
    proc.send_signal(sig)
    rc = proc.wait(30)
    err = proc.stderr.read()
    assert _sha(previous) == before
    assert not _children(proc.pid) or not any(_alive(w) for w in _children(proc.pid))
    if sig == signal.SIGTERM:
        assert rc == 143 and "Traceback" not in err, err
        assert _leftovers(previous) == []
    else:
        assert rc == -signal.SIGKILL
        _dead_build_files_removed_by_the_next_writer(previous, proc.pid, data_dir)


def _dead_build_files_removed_by_the_next_writer(previous: Path, pid: int, data_dir: Path) -> None:
    """After a kill -9 only the dead build's own files are left (its lock file, unlocked, and its
    temporary store: the streaming build writes into it during the solve); the next writer
    removes them, and nobody is told the store is being rebuilt meanwhile."""
    from exopareto import store
    from exopareto.store.integrity import inspect_store

    allowed = {f"{previous.name}.lock", f".{previous.name}.tmp-{pid}", f".{previous.name}.tmp-{pid}.wal"}
    assert set(_leftovers(previous)) <= allowed, _leftovers(previous)
    assert not store.is_being_rebuilt(previous)           # no stale "being rebuilt"
    assert inspect_store(previous).kind == "ok"
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "import-reference", "--db", str(previous),
                        "--data", str(data_dir), "--no-cross-check"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert _leftovers(previous) == []


def test_a_second_writer_during_a_build_fails_clearly_and_loses_nothing(previous, data_dir):
    from exopareto import store

    proc = _start_build(previous, data_dir)
    _wait_for(lambda: store.is_being_rebuilt(previous), 60, "the build to take the lock")
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "import-reference", "--db", str(previous),
                        "--data", str(data_dir), "--no-cross-check"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "being written by another process" in r.stderr and "Traceback" not in r.stderr
    assert f"PID {proc.pid}" in r.stderr
    out, err = proc.communicate(timeout=180)
    assert proc.returncode == 0, err
    assert "wrote 159 simulations" in out
    info = store.store_info(previous)
    assert sum(info["simulations"]["exopareto"]["noload"].values()) == 159
    assert sum(n for c in info["simulations"]["reference"].values() for n in c.values()) == 104  # carried
    assert {r["status"] for r in store.verify_checksums(previous)} == {"ok"}
    assert _leftovers(previous) == []
    # the checksum covers every table of the source, the joint reactions too
    import duckdb

    con = duckdb.connect(str(previous))
    n = con.execute("SELECT count(*) FROM reaction_peaks").fetchall()[0][0]
    con.execute("UPDATE reaction_peaks SET peak_n = peak_n + 1 WHERE sim_id = (SELECT min(sim_id) FROM reaction_peaks)"
                ).fetchall()
    con.close()
    res = {r["source"]: r for r in store.verify_checksums(previous)}
    assert n > 0 and res["exopareto"]["status"] == "mismatch" and "reaction_peaks" in res["exopareto"]["detail"]
