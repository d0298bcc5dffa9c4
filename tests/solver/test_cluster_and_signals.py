"""Issue 23, class 4: no hang and no traceback for any Dask address; SIGTERM exits 143 promptly.

The Dask addresses are loopback listeners made here (a silent one that accepts and never answers,
one answering garbage), a closed port, ``ucx://`` (UCX-Py is not installed), ``tls://`` without
certificates and malformed addresses.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

pytest.importorskip("distributed")

from exopareto.solver import cluster  # noqa: E402
from exopareto.solver.cluster import ClusterError  # noqa: E402


@pytest.fixture
def listener():
    """A loopback TCP listener: mode 'silent' accepts and never answers, 'garbage' answers junk."""
    socks = []

    def make(mode: str) -> str:
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen(8)
        socks.append(s)
        conns = []

        def run():
            while True:
                try:
                    c, _ = s.accept()
                except OSError:
                    return
                conns.append(c)
                if mode == "garbage":
                    try:
                        c.sendall(b"HTTP/1.0 200 OK\r\n\r\n" + bytes(range(256)) * 8)
                    except OSError:
                        pass

        threading.Thread(target=run, daemon=True).start()
        return f"127.0.0.1:{s.getsockname()[1]}"

    yield make
    for s in socks:
        s.close()


@pytest.mark.parametrize("kind", ["silent", "garbage", "closed", "ucx", "tls", "no_scheme", "bad_scheme",
                                  "no_port"])
def test_every_address_is_a_clear_error_within_the_timeout(listener, kind):
    addr = {"silent": lambda: "tcp://" + listener("silent"), "garbage": lambda: "tcp://" + listener("garbage"),
            "closed": lambda: "tcp://127.0.0.1:1", "ucx": lambda: "ucx://127.0.0.1:8786",
            "tls": lambda: "tls://" + listener("silent"), "no_scheme": lambda: "127.0.0.1:8786",
            "bad_scheme": lambda: "http://127.0.0.1:8786", "no_port": lambda: "tcp://"}[kind]()
    t0 = time.monotonic()
    with pytest.raises(ClusterError, match="--scheduler"):
        cluster.check_scheduler(addr, timeout_s=2.0)
    assert time.monotonic() - t0 < 10.0


def test_a_real_scheduler_passes_the_probe():
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                      silence_logs=40) as lc:
        cluster.check_scheduler(lc.scheduler_address, timeout_s=5.0)
        client = cluster.connect_client(lc.scheduler_address, timeout_s=5.0)
        try:
            assert sum(client.nthreads().values()) == 1
        finally:
            client.close()


class _NoWorkers:
    """A client whose cluster has no worker (as after its only worker was killed)."""

    def nthreads(self, callback_timeout=None):
        return {}


def test_waiting_with_no_worker_left_is_an_error_not_a_hang(monkeypatch):
    from distributed import Future  # noqa: F401 - the real wait() is used on an empty-handed future set

    monkeypatch.setattr(cluster, "NO_WORKERS_S", 0.5)
    monkeypatch.setattr(cluster, "POLL_S", 0.1)
    import distributed

    monkeypatch.setattr(distributed, "wait", lambda fs, timeout, return_when: (_ for _ in ()).throw(TimeoutError()))
    t0 = time.monotonic()
    with pytest.raises(ClusterError, match="no worker"):
        cluster.wait_any(_NoWorkers(), {object()}, "tcp://127.0.0.1:1")
    assert time.monotonic() - t0 < 5.0


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["silent", "garbage", "ucx", "tls"])
def test_build_db_refuses_a_bad_scheduler_with_one_line(tmp_path, listener, kind):
    addr = {"silent": "tcp://" + listener("silent"), "garbage": "tcp://" + listener("garbage"),
            "ucx": "ucx://127.0.0.1:8786", "tls": "tls://" + listener("silent")}[kind]
    r = subprocess.run([sys.executable, "-m", "exopareto.cli", "build-db", "--db", str(tmp_path / "s.duckdb"),
                        "--executor", "dask", "--scheduler", addr], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("error:")] and "--scheduler" in r.stderr
    assert not (tmp_path / "s.duckdb").exists()


SLEEPER = """
import sys, time
import exopareto.cli as cli

def work(_):
    time.sleep(60)

def cmd(args):
    from exopareto.solver.build import make_process_pool, terminate_pool
    pool = make_process_pool(2)   # the build's own pool (workers: SIGTERM default, die with the parent)
    try:
        futs = [pool.submit(work, i) for i in range(4)]
        print('ready', flush=True)   # inside the try: a SIGTERM right after it still stops the pool
        futs[0].result()
    except BaseException:
        terminate_pool(pool)
        raise

import argparse
cli.build_parser = lambda argv: (lambda p: (p.set_defaults(func=cmd), p)[1])(argparse.ArgumentParser())
sys.argv = ['solver']
cli.main()
"""


@pytest.mark.parametrize("attempt", range(3))
def test_sigterm_exits_143_promptly_with_a_process_pool(tmp_path, attempt):
    """The pool's manager thread must not keep the interpreter from exiting (3 of ~26 did)."""
    f = tmp_path / "sleeper.py"
    f.write_text(SLEEPER)
    p = subprocess.Popen([sys.executable, str(f)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.3 * attempt)
    t0 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    try:
        rc = p.wait(20)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("SIGTERM: no exit within 20 s")
    try:   # bounded: a worker left alive would hold stderr open and hang a plain read()
        _, err = p.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        p.kill()
        pytest.fail("stderr still open 20 s after exit: a pool worker outlived the process")
    assert rc == 143 and "terminated (SIGTERM)" in err and "Traceback" not in err, err
    assert time.monotonic() - t0 < 20


def test_sigterm_during_start_up_is_no_traceback():
    code = ("import os, signal, sys, exopareto.cli as cli\n"
            "orig = cli.build_parser\n"
            "def slow(argv):\n    os.kill(os.getpid(), signal.SIGTERM)\n    return orig(argv)\n"
            "cli.build_parser = slow\nsys.argv = ['solver', 'db', 'info']\ncli.main()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr


def test_sigterm_turned_into_a_library_error_still_exits_143(monkeypatch, capsys):
    """DuckDB turns the Terminated raised inside a query into ``RuntimeError: Query interrupted``
    (seen in CI: test_kill's SIGTERM during the schema write exited 1 with a traceback). After a
    SIGTERM any exception is a termination: 143, one line, no traceback."""
    import argparse

    import exopareto.cli as cli

    def cmd(args):
        cli._SIGNALLED = signal.SIGTERM   # what the SIGTERM handler records before raising
        raise RuntimeError("Query interrupted")

    monkeypatch.setattr(cli, "build_parser", lambda argv: (lambda p: (p.set_defaults(func=cmd), p)[1])(
        argparse.ArgumentParser()))
    assert cli.main([]) == 143
    err = capsys.readouterr().err
    assert "terminated (SIGTERM)" in err and "Traceback" not in err
    # without a SIGTERM the same error is not disguised as one
    def cmd2(args):
        raise RuntimeError("Query interrupted")

    monkeypatch.setattr(cli, "build_parser", lambda argv: (lambda p: (p.set_defaults(func=cmd2), p)[1])(
        argparse.ArgumentParser()))
    with pytest.raises(RuntimeError):
        cli.main([])
