"""The polars-free trial table (``bonab2021.trial_rows``) used by ``load_trials`` and ``solver run``
on the real data: the same rows, types and toe-off estimates as the public polars DataFrame
(``load_trial_table``), one toe-off estimation, and raw CSVs parsed to the same doubles as
Python's ``float``."""

import math
import subprocess
import sys

import numpy as np
import polars as pl
import pytest

from exopareto.datasets import bonab2021


def test_rows_are_the_table(data_dir):
    rows = bonab2021.trial_rows(data_dir)
    table = bonab2021.load_trial_table(data_dir)
    assert table.columns == list(bonab2021.TABLE_COLUMNS)
    assert table.schema["trial"] == pl.Int64 and table.schema["toe_off_pct"] == pl.Float64
    assert table.to_dicts() == rows                                      # values and order
    for r in rows:                                                       # plain Python types
        assert type(r["trial"]) is int and type(r["column"]) is int and type(r["toe_off_pct"]) is float
        assert type(r["toe_off_estimated"]) is bool and math.isfinite(r["toe_off_pct"])
    assert sum(r["toe_off_estimated"] for r in rows) == 3


def test_toe_off_estimate_equals_polars_means_bit_for_bit(data_dir):
    """The estimate (subject's other-condition mean + mean shift of the others) from polars'
    group means, as the DataFrame implementation computed it before: identical floats."""
    table = bonab2021.load_trial_table(data_dir)
    known = table.filter(~pl.col("toe_off_estimated"))
    m = {(s, c): v for s, c, v in known.group_by("subject_id", "condition").agg(pl.col("toe_off_pct").mean())
         .iter_rows()}
    est = table.filter(pl.col("toe_off_estimated"))
    for sid, cond in zip(est["subject_id"], est["condition"]):
        other = "noload" if cond == "loaded" else "loaded"
        partners = [s for s in bonab2021.SUBJECTS if s != sid and (s, cond) in m and (s, other) in m]
        expected = m[(sid, other)] + float(np.mean([m[(s, cond)] - m[(s, other)] for s in partners]))
        got = est.filter((pl.col("subject_id") == sid) & (pl.col("condition") == cond))["toe_off_pct"]
        assert got.to_list() == [expected] * len(got)


def test_public_estimate_toe_off_is_the_same_implementation(data_dir):
    table = bonab2021.load_trial_table(data_dir)
    blanked = table.with_columns(pl.when(pl.col("toe_off_estimated")).then(None)
                                 .otherwise(pl.col("toe_off_pct")).alias("toe_off_pct"))
    assert blanked["toe_off_pct"].null_count() == 3
    assert bonab2021.estimate_toe_off(blanked).equals(table)


def test_load_trials_does_not_import_polars(data_dir):
    code = ("import sys; from exopareto.datasets import bonab2021; "
            f"t = bonab2021.load_trials({str(data_dir)!r}, n_frames=100, keys=[('10', 2, 'loaded')]); "
            "assert t[0].toe_off_estimated; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'polars'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_raw_csvs_parse_to_python_floats(data_dir):
    for name in bonab2021.raw_file_names():
        path = data_dir / "raw" / name
        cond, joint, qty = name[:-4].split("_")
        got = bonab2021.read_raw_csv(path, joint=joint, quantity=qty)
        ref = np.array([[float(v) for v in ln.split(",")] for ln in path.read_text().splitlines()[:bonab2021.N_FRAMES]])
        assert got.shape == (999, 21) and np.array_equal(got.view(np.int64), ref.view(np.int64)), name


def test_cells_numpy_refuses_but_python_reads_are_kept(data_dir, tmp_path):
    # '1_0' is a Python float (10.0) that NumPy's parser refuses: the float() path reads it as before
    src = data_dir / "raw" / "noload_hip_moment.csv"
    lines = src.read_text().splitlines()
    cells = lines[4].split(",")
    cells[2] = "1_0"
    lines[4] = ",".join(cells)
    p = tmp_path / "noload_hip_moment.csv"
    p.write_text("\n".join(lines) + "\n")
    got = bonab2021.read_raw_csv(p, joint="hip", quantity="moment")
    assert got[4, 2] == 10.0
    ref = bonab2021.read_raw_csv(src, joint="hip", quantity="moment")
    mask = np.ones_like(got, bool)
    mask[4, 2] = False
    assert np.array_equal(got[mask], ref[mask])
    # and a bad cell still names file, column and row
    cells[2] = "1.2.3"
    lines[4] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(bonab2021.DataError, match=r"noload_hip_moment\.csv.*column 3 \(subject 05 trial 3\).*row 5"):
        bonab2021.read_raw_csv(p, joint="hip", quantity="moment")
