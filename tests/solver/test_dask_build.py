"""`build_db(executor='dask')` on a 2-worker Dask LocalCluster writes exactly the store of the local
build (real data; a subset: 2 trials × 75 configurations at 100 frames, 2 work units per trial).

The cluster uses worker processes (processes=True, 1 thread each): the units, trials and
geometries are then really pickled between processes, as on a cluster. Runs in CI: .ci/run
installs the [dask] extra."""

import duckdb
import pytest

distributed = pytest.importorskip("distributed", reason="Dask distributed (extra [dask]) not installed")

from exopareto.solver import build  # noqa: E402
from exopareto.solver.simulate import SolverOptions  # noqa: E402

PICK = [("05", 1, "noload"), ("12", 1, "loaded")]
OPTS = SolverOptions(n_frames=100)


def _rows(db, sql):
    con = duckdb.connect(str(db), read_only=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def test_dask_local_cluster_equals_local_build(tmp_path, data_dir):
    kw = dict(extra_limits=[45.0], options=OPTS, unit_configs=64, trial_filter=lambda t: t.key in PICK)
    local = tmp_path / "local.duckdb"
    build.build_db(local, data_dir, jobs=1, **kw)
    seen = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as cluster, distributed.Client(cluster) as client:
        dask_db = tmp_path / "dask.duckdb"
        s = build.build_db(dask_db, data_dir, executor="dask", scheduler=client,
                           progress=lambda d, n, t: seen.append(d), **kw)
        assert s["executor"] == "dask" and s["work_units"] == 4 and s["simulations"] == 150
    assert seen[-1] == 150
    sql = "SELECT * FROM v_simulations ORDER BY ALL"
    ref = _rows(local, sql)
    assert len(ref) == 150 and _rows(dask_db, sql) == ref
    for sql in ("SELECT * FROM v_muscle_activations ORDER BY ALL", "SELECT * FROM reaction_peaks ORDER BY ALL"):
        assert _rows(dask_db, sql) == _rows(local, sql)


def test_dask_needs_a_scheduler(tmp_path):
    with pytest.raises(ValueError, match="--scheduler"):
        build.build_db(tmp_path / "x.duckdb", executor="dask")
