"""Importer of the reference study's grid (datasets/reference.py, `solver import-reference`).

Runs on the real bonab2021 reference files (read where they lie); the error cases use broken
copies of grid.csv written to tmp_path inside the tests.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import duckdb
import polars as pl
import pytest

from exopareto.datasets import DataError
from exopareto.datasets import reference as ref
from exopareto.datasets.bonab2021 import default_data_dir, load_trial_table
from exopareto.solver.reference_import import import_reference

DATA = Path(default_data_dir())
GRID = DATA / "reference" / "grid.csv"
pytestmark = pytest.mark.skipif(not GRID.exists(), reason="bonab2021 reference data not available")


@pytest.fixture(scope="module")
def sims() -> pl.DataFrame:
    return ref.load_reference_grid(DATA)


@pytest.fixture(scope="module")
def keys():
    t = load_trial_table(DATA)
    return {(s, int(tr), c) for s, tr, c in zip(t["subject_id"], t["trial"], t["condition"])}


def test_real_grid_rows_and_counts(sims):
    assert sims.height == 2226
    counts = {(c, d): n for c, d, n in sims.group_by("condition", "device").len().iter_rows()}
    assert counts == {("noload", "none"): 21, ("loaded", "none"): 21, ("noload", "mono"): 546,
                      ("noload", "bi"): 546, ("loaded", "mono"): 546, ("loaded", "bi"): 546}
    nr = ref.not_run(sims)
    assert nr.height == 10
    assert set(nr["subject_id"]) == {"10"} and set(nr["trial"]) == {2} and set(nr["condition"]) == {"loaded"}
    assert nr.filter(pl.col("device") == "bi").height == 7
    assert set(nr.filter(pl.col("device") == "mono")["label"]) == {"Ab", "Cb", "Dd"}
    # not-run rows keep NULL values
    assert sims.filter(pl.col("status") == "not_run")["metabolic_w_per_kg"].null_count() == 10


def test_labels_match_limits(sims):
    tl = sims.filter(~pl.col("label").is_in(["unassisted", "ideal"]))
    for label, hip, knee in tl.select("label", "hip_limit_nm", "knee_limit_nm").unique().iter_rows():
        assert ref.label_limits(label) == (hip, knee)
    assert ref.label_limits("Cb") == (50.0, 60.0)
    assert sims.filter(pl.col("label") == "ideal")["hip_limit_nm"].null_count() == 84


def test_physics_of_imported_values(sims):
    ok = sims.filter(pl.col("status") == "ok")
    # gross metabolic rate of walking: a few W/kg (basal 1.2 W/kg + muscles)
    m = ok["metabolic_w_per_kg"].drop_nulls()
    assert 2.0 < m.min() and m.max() < 15.0
    # mean|P| = p+ + p- where all three exist (derived for ideal pos, source for torque-limited abs)
    both = ok.drop_nulls(["hip_abs_power_w_per_kg", "hip_pos_power_w_per_kg", "hip_neg_power_w_per_kg"])
    d = (both["hip_abs_power_w_per_kg"] - both["hip_pos_power_w_per_kg"] - both["hip_neg_power_w_per_kg"]).abs()
    assert d.max() < 1e-9
    # the mono loaded torque-limited knee positive power is missing in the source
    ml = ok.filter((pl.col("condition") == "loaded") & (pl.col("device") == "mono") & (pl.col("label") != "ideal"))
    assert ml["knee_pos_power_w_per_kg"].null_count() == ml.height


def test_cross_check_against_verbatim_sources(sims):
    checked = ref.cross_check_sources(sims, DATA / "reference")
    assert len(checked) >= 40


def _broken_copy(tmp_path: Path, edit) -> Path:
    lines = GRID.read_text().splitlines()
    lines = edit(lines)
    p = tmp_path / "grid.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def _set_cell(lines, row, col, value):
    cells = lines[row].split(",")
    cells[ref.GRID_COLUMNS.index(col)] = value
    lines[row] = ",".join(cells)
    return lines


@pytest.mark.parametrize("edit,field,row", [
    (lambda L: [L[0].replace("metabolic_w_per_kg", "metabolic")] + L[1:], "header", 1),
    (lambda L: _set_cell(L, 5, "metabolic_w_per_kg", "abc"), "metabolic_w_per_kg", 6),
    (lambda L: _set_cell(L, 5, "metabolic_w_per_kg", "nan"), "metabolic_w_per_kg", 6),
    (lambda L: _set_cell(L, 100, "hip_pos_power_w_per_kg", "-0.5"), "hip_pos_power_w_per_kg", 101),
    (lambda L: _set_cell(L, 100, "hip_limit_nm", "65"), "hip_limit_nm", 101),
    (lambda L: _set_cell(L, 3, "subject_id", "99"), "subject_id", 4),
    (lambda L: _set_cell(L, 70, "label", "Zz"), "label", 71),
])
def test_broken_copies_name_field_and_row(tmp_path, keys, edit, field, row):
    p = _broken_copy(tmp_path, edit)
    with pytest.raises(DataError) as e:
        ref.read_grid_csv(p, keys)
    assert e.value.field == field and e.value.row == row and str(p) in str(e.value)


def test_broken_copy_row_count_and_order(tmp_path, keys):
    p = _broken_copy(tmp_path, lambda L: L[:-1])
    with pytest.raises(DataError, match="2225 data rows"):
        ref.read_grid_csv(p, keys)
    # swap two configuration rows: the order check names the row
    def swap(L):
        L[60], L[61] = L[61], L[60]
        return L
    p = _broken_copy(tmp_path, swap)
    with pytest.raises(DataError) as e:
        ref.read_grid_csv(p, keys)
    assert e.value.row == 61


def test_import_reference_writes_store_and_keeps_it_on_error(tmp_path):
    db = tmp_path / "ref.duckdb"
    s = import_reference(DATA, db)
    assert s["simulations"] == 2226 and len(s["not_run"]) == 10
    con = duckdb.connect(str(db), read_only=True)
    try:
        st = dict(con.execute("SELECT status, count(*) FROM simulations WHERE source='reference' GROUP BY 1").fetchall())
        assert st == {"ok": 2216, "not_run": 10}
        prov = dict(con.execute("SELECT key, value FROM provenance WHERE source='reference'").fetchall())
        assert prov["data_checksum_sha256"] == ref.file_sha256(GRID)
        assert "noload unassisted" in prov["notes"] and "created_at" in prov and "data_source" in prov
        assert con.execute("SELECT count(*) FROM trials").fetchone()[0] == 42
        assert con.execute("SELECT count(*) FROM v_profiles WHERE source='reference'").fetchone()[0] == 0
        red = con.execute("SELECT avg(metabolic_reduction_pct) FROM v_simulations WHERE source='reference' "
                          "AND condition='loaded' AND label='ideal'").fetchone()[0]
        assert 5 < red < 40
    finally:
        con.close()
    # a broken data folder must leave the store intact
    bad = tmp_path / "bad"
    shutil.copytree(DATA, bad, ignore=shutil.ignore_patterns("raw"))
    (bad / "reference").chmod(0o755)
    (bad / "reference" / "grid.csv").chmod(0o644)
    (bad / "reference" / "grid.csv").write_text(GRID.read_text().replace("noload,none", "noload,nothing", 1))
    before = db.stat().st_mtime_ns
    with pytest.raises(DataError, match="device"):
        import_reference(bad, db)
    assert db.stat().st_mtime_ns == before
    con = duckdb.connect(str(db), read_only=True)
    assert con.execute("SELECT count(*) FROM simulations").fetchone()[0] == 2226
    con.close()


def test_cli_import_reference(tmp_path, capsys):
    from exopareto.cli import main

    db = tmp_path / "cli.duckdb"
    assert main(["import-reference", "--db", str(db), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["simulations"] == 2226 and len(out["not_run"]) == 10
    assert main(["import-reference", "--db", str(db)]) == 0  # idempotent re-import
    text = capsys.readouterr().out
    assert "10 simulations never run" in text and "noload" in text
