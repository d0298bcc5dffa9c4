"""Issue 23, class 4 (Dask): a worker or the scheduler killed mid-build, on a REAL loopback cluster
(scheduler and single-thread workers as processes, scripts/hostile_campaign.py ``dask_cluster``).

Each build is `solver build-db --executor dask` on the real data (subjects 05 and 07, both
conditions, 100 frames: 12 work units), the kill (SIGKILL) lands after the first unit finished.
Expected: the build completes when a worker is left or joins (the killed worker's tasks run again:
the trials are task arguments the scheduler keeps, not scattered data) and its store passes
`db info --check`; otherwise one error line within bounded time. Always: no traceback, the previous
store byte-identical when nothing was written, the writer lock released, no file left behind.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

import hostile_campaign as hc  # noqa: E402
from fuzzing import Stats  # noqa: E402
from synthetic_store import build_synthetic_store  # noqa: E402

from exopareto.solver import cluster  # noqa: E402
from exopareto.solver.cluster import ClusterError  # noqa: E402


@pytest.fixture
def good(tmp_path) -> Path:
    return build_synthetic_store(tmp_path / "good" / "good.duckdb", extra_sources=("reference",))


def _scenario(good, tmp_path, data_dir, n_workers, action, **kw):
    st = Stats()
    o = hc.dask_scenario("t", good, tmp_path, data_dir, st, n_workers, action, **kw)
    return o, st


@pytest.mark.slow
def test_the_only_worker_killed_mid_build_is_one_line_and_the_store_is_kept(good, tmp_path, data_dir):
    o, st = _scenario(good, tmp_path, data_dir, 1, hc._kill_worker(0), expect="refuse")
    assert o.kind == "refused" and "no worker for 15 s" in o.detail and "nothing was written" in o.detail, o
    assert st.findings() == [], st.findings()
    assert float(o.mutation.split()[2]) < hc.DASK_NO_WORKER_S + 30   # bounded: the wait, then a poll


@pytest.mark.slow
def test_one_of_two_workers_killed_mid_build_the_build_completes(good, tmp_path, data_dir):
    o, st = _scenario(good, tmp_path, data_dir, 2, hc._kill_worker(0), expect="complete")
    assert o.kind == "accepted" and "wrote 636 simulations" in o.detail, o
    assert st.findings() == [], st.findings()


@pytest.mark.slow
def test_the_scheduler_killed_mid_build_is_one_line_without_distributeds_tracebacks(good, tmp_path, data_dir):
    o, st = _scenario(good, tmp_path, data_dir, 1, hc._kill_scheduler, expect="refuse")
    assert o.kind == "refused" and "lost the scheduler" in o.detail, o   # traceback → kind 'traceback'
    assert st.findings() == [], st.findings()


def test_the_no_worker_wait_is_configurable_and_checked(monkeypatch):
    monkeypatch.delenv("EXOPARETO_DASK_NO_WORKER_S", raising=False)
    assert cluster.no_workers_s() == cluster.NO_WORKERS_S == 60.0
    monkeypatch.setenv("EXOPARETO_DASK_NO_WORKER_S", "2.5")
    assert cluster.no_workers_s() == 2.5
    for bad in ("abc", "0", "-1", "nan", "inf", "1e9"):
        monkeypatch.setenv("EXOPARETO_DASK_NO_WORKER_S", bad)
        with pytest.raises(ClusterError, match="EXOPARETO_DASK_NO_WORKER_S"):
            cluster.no_workers_s()


def test_distributeds_own_error_records_lose_their_tracebacks(capsys):
    """distributed logs a lost scheduler as ERROR records with an empty message and a chained
    traceback; through its handlers (with the filter) they print nothing, a message keeps one line."""
    log = logging.getLogger("distributed.client")
    handler = logging.StreamHandler(sys.stderr)
    parent = logging.getLogger("distributed")
    parent.addHandler(handler)
    try:
        cluster.quiet_tracebacks()
        try:
            raise ConnectionRefusedError(111, "Connection refused")
        except ConnectionRefusedError:
            log.error("", exc_info=True)
            log.error("reconnecting failed", exc_info=True)
    finally:
        parent.removeHandler(handler)
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.strip().splitlines() == ["reconnecting failed"], err


@pytest.mark.slow
def test_a_scheduler_that_stops_answering_mid_build_is_one_line_not_a_hang(good, tmp_path, data_dir):
    """SIGSTOP of the scheduler mid-build: its socket stays open and nothing answers (before the
    deadline on ``client.nthreads`` the build hung > 135 s holding the writer lock)."""
    o, st = _scenario(good, tmp_path, data_dir, 1, hc._stop_scheduler, expect="refuse")
    assert o.kind == "refused" and "stopped answering" in o.detail, o
    assert float(o.mutation.split()[2]) < 2 * cluster.CONNECT_TIMEOUT_S + 10, o
    assert st.findings() == [], st.findings()


def test_asking_a_silent_scheduler_for_its_threads_has_a_deadline():
    """cluster.nthreads passes a deadline to distributed and turns its expiry into one line (a fake
    client standing for a scheduler that never answers)."""
    asked = []

    class Silent:
        def nthreads(self, callback_timeout=None):
            asked.append(callback_timeout)
            raise TimeoutError()

    with pytest.raises(ClusterError, match="stopped answering .no reply within 10 s"):
        cluster.nthreads(Silent(), "tcp://x:1")
    assert asked == [cluster.CONNECT_TIMEOUT_S]
