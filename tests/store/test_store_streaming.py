"""Chunked writes of one source (store.begin_source / append_simulations / finish_source).

SYNTHETIC rows made up in this test (a few simulations with profiles): what is checked is the
write API — ids from sim_key independent of the chunks' order, and the same views as one
replace_source — not any physics."""

import duckdb
import polars as pl
import pytest

from exopareto import store


def _chunk(keys):
    sims = pl.DataFrame({
        "sim_key": keys, "subject_id": ["05"] * len(keys), "trial": [1] * len(keys),
        "condition": ["noload"] * len(keys),
        "device": ["none" if k == 0 else "mono" for k in keys],
        "label": ["unassisted" if k == 0 else f"H{30 + k}K40" for k in keys],
        "hip_limit_nm": [None if k == 0 else 30.0 + k for k in keys],
        "knee_limit_nm": [None if k == 0 else 40.0 for k in keys],
        "metabolic_w_per_kg": [4.0 - 0.1 * k for k in keys], "status": ["ok"] * len(keys)})
    prof = pl.DataFrame({"sim_key": [k for k in keys for _ in range(3)],
                         "gait_pct": [0.0, 50.0, 100.0] * len(keys),
                         "hip_torque_nm": [float(k) for k in keys for _ in range(3)]})
    return sims, prof


def _dump(db):
    con = duckdb.connect(str(db), read_only=True)
    try:
        return (con.execute("SELECT * FROM v_simulations ORDER BY ALL").fetchall(),
                con.execute("SELECT * FROM v_profiles ORDER BY ALL").fetchall(),
                con.execute("SELECT * FROM configurations ORDER BY ALL").fetchall())
    finally:
        con.close()


def test_chunks_in_any_order_equal_one_replace(tmp_path):
    one, fwd, rev = tmp_path / "one.duckdb", tmp_path / "fwd.duckdb", tmp_path / "rev.duckdb"
    with store.atomic_store(one) as con:
        sims, prof = _chunk(list(range(6)))
        assert store.replace_source(con, "exopareto", sims, prof) == 6
    parts = [[0, 1], [2, 3, 4], [5]]
    for db, order in ((fwd, parts), (rev, parts[::-1])):
        with store.atomic_store(db, memory_limit="256MB", threads=1) as con:
            first = store.begin_source(con, "exopareto")
            assert first == 1
            for keys in order:
                assert store.append_simulations(con, "exopareto", first, *_chunk(keys)) == len(keys)
            assert store.finish_source(con, "exopareto", provenance={"k": "v"}) == 6
    assert _dump(fwd) == _dump(one) == _dump(rev)
    sims = _dump(rev)[0]
    # the reduction is computed against the unassisted row, which came in the last chunk
    red = {r[5]: r[9] for r in sims}
    assert red["H31K40"] == pytest.approx(100 * 0.1 / 4.0)


def test_begin_source_keeps_other_sources_and_numbers_after_them(tmp_path):
    db = tmp_path / "s.duckdb"
    with store.atomic_store(db) as con:
        store.replace_source(con, "reference", *_chunk([0, 1, 2]))
    with store.atomic_store(db, replacing_source="exopareto") as con:
        first = store.begin_source(con, "exopareto")
        assert first == 4          # after the reference's ids 1…3
        store.append_simulations(con, "exopareto", first, *_chunk([1, 0]))
        store.finish_source(con, "exopareto")
    con = duckdb.connect(str(db), read_only=True)
    rows = con.execute("SELECT source, sim_id, label FROM simulations ORDER BY sim_id").fetchall()
    con.close()
    assert rows == [("reference", 1, "unassisted"), ("reference", 2, "H31K40"), ("reference", 3, "H32K40"),
                    ("exopareto", 4, "unassisted"), ("exopareto", 5, "H31K40")]
