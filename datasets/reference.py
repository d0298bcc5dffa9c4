"""Importer of an externally computed grid: the reference study's CMC results (docs/calculator.md#reference-grid-importer).

``load_reference_grid(data_dir)`` parses ``reference/grid.csv`` of the bonab2021 data folder (see
its README) into a polars frame with the columns of the store's ``simulations`` table (minus
``sim_id``/``source``, plus ``sim_key``), ready for ``exopareto.store.replace_source``. It validates:

- the header (exact column names and order);
- the row count (2,226 = 7 subjects × 3 trials × 2 conditions × (1 + 2 × 26));
- every numeric cell (a number or empty; no NaN/inf text; powers ≥ 0; metabolic rate > 0);
- conditions, devices, subjects and trials known (trials from ``trials.csv``);
- the configuration labels and their limits: ``Aa``…``Ee`` with hip letter A–E = 70…30 N·m and
  knee letter a–e = 70…30 N·m, empty limits for ``unassisted``/``ideal``;
- the block order of the source files (condition noload→loaded; device none, bi, mono;
  unassisted/ideal blocks subject-major with trials inner; torque-limited blocks subject-trial
  outer × configuration inner, hip limit outer 70→30, knee inner 70→30);
- no duplicate simulation, and every trial × configuration present.

A row whose numeric cells are all empty is a simulation never run in the source (ten of them):
it is kept with NULL values and status 'not_run'.

Derived at import (documented in the provenance): for ideal devices the positive power is derived
as abs − neg (the identity mean|P| = p⁺ + p⁻, the same identity grid.csv already used to derive
the torque-limited absolute power). Nothing else is filled in.

``cross_check_sources`` compares the blocks of ``grid.csv`` with the verbatim source files under
``reference/source`` as listed in ``grid_sources.csv`` (21- or 525-row files).
"""

from __future__ import annotations

import csv
import hashlib
import math
from pathlib import Path

import numpy as np
import polars as pl

from .errors import DataError

GRID_COLUMNS = (
    "condition", "device", "label", "hip_limit_nm", "knee_limit_nm", "subject_id", "trial",
    "metabolic_w_per_kg", "hip_abs_power_w_per_kg", "knee_abs_power_w_per_kg",
    "hip_pos_power_w_per_kg", "knee_pos_power_w_per_kg", "hip_neg_power_w_per_kg",
    "knee_neg_power_w_per_kg", "hip_max_pos_power_w_per_kg", "knee_max_pos_power_w_per_kg",
)
NUMERIC_COLUMNS = GRID_COLUMNS[7:]
CONDITION_ORDER = ("noload", "loaded")
DEVICE_ORDER = ("none", "bi", "mono")
HIP_LETTERS = "ABCDE"
KNEE_LETTERS = "abcde"
LIMITS_NM = (70.0, 60.0, 50.0, 40.0, 30.0)   #: letter index → peak-torque limit (N·m)
TORQUE_LIMITED_LABELS = tuple(h + k for h in HIP_LETTERS for k in KNEE_LETTERS)
EXPECTED_ROWS = 2226

KNOWN_NOLOAD_INCONSISTENCY = (
    "Versions (reference/README.md): the noload unassisted rates come from the authors' repository "
    "commit 2724da8 (mean 6.59 W/kg), the version the published noload figures were computed from; "
    "the repository's newest noload unassisted table (mean 7.19 W/kg) is from a different run than "
    "the noload assisted tables. Loaded tables are the newest versions. Imported as is, not adjusted.")

#: Columns of the store's ``simulations`` table that the reference grid does not have.
_NULL_SIM_COLUMNS = {
    "muscle_metabolic_w_per_kg": pl.Float64, "hip_peak_torque_nm": pl.Float64,
    "knee_peak_torque_nm": pl.Float64, "reserve_rms_nm": pl.Float64, "reserve_peak_nm": pl.Float64,
    "hip_reserve_rms_pct": pl.Float64, "knee_reserve_rms_pct": pl.Float64,
    "hip_reserve_peak_pct": pl.Float64, "knee_reserve_peak_pct": pl.Float64,
    "n_frames": pl.Int32, "n_frames_failed": pl.Int32, "solve_time_s": pl.Float64,
}


def default_reference_dir(data_dir: str | Path | None = None) -> Path:
    """``<data_dir>/reference`` (data_dir defaults to the bonab2021 folder)."""
    from .bonab2021 import default_data_dir

    return Path(data_dir if data_dir is not None else default_data_dir()) / "reference"


def label_limits(label: str) -> tuple[float, float]:
    """(hip, knee) limits in N·m of a torque-limited label such as 'Cb' → (50, 60)."""
    if len(label) != 2 or label[0] not in HIP_LETTERS or label[1] not in KNEE_LETTERS:
        raise ValueError(f"label {label!r} is not Aa…Ee")
    return LIMITS_NM[HIP_LETTERS.index(label[0])], LIMITS_NM[KNEE_LETTERS.index(label[1])]


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _trial_keys(data_dir: Path | None) -> set[tuple[str, int, str]]:
    from .bonab2021 import load_trial_table

    t = load_trial_table(data_dir)
    return {(s, int(tr), c) for s, tr, c in zip(t["subject_id"], t["trial"], t["condition"])}


def _parse_float(text: str, file: str, field: str, row: int) -> float:
    text = text.strip()
    if text == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DataError(f"{text!r} is not a number", file=file, field=field, row=row) from None
    if not math.isfinite(value):
        raise DataError(f"{text!r} is not a finite number (leave the cell empty for a missing value)",
                        file=file, field=field, row=row)
    return value


def expected_order(subjects: list[str], trials: list[int]) -> list[tuple[str, str, str, str, int]]:
    """(condition, device, label, subject, trial) in the order of grid.csv / the source files."""
    out = []
    st = [(s, t) for s in subjects for t in trials]
    for cond in CONDITION_ORDER:
        out += [(cond, "none", "unassisted", s, t) for s, t in st]
        for dev in ("bi", "mono"):
            out += [(cond, dev, "ideal", s, t) for s, t in st]
            out += [(cond, dev, lab, s, t) for s, t in st for lab in TORQUE_LIMITED_LABELS]
    return out


def read_grid_csv(path: str | Path, trial_keys: set[tuple[str, int, str]] | None = None,
                  expected_rows: int | None = EXPECTED_ROWS, check_order: bool = True) -> pl.DataFrame:
    """Parse and validate a reference ``grid.csv``; return the raw table (NaN → null)."""
    path = Path(path)
    name = str(path)
    if not path.exists():
        raise DataError("file not found", file=name)
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = next(reader)
        except StopIteration:
            raise DataError("file is empty", file=name, row=1) from None
        if tuple(h.strip() for h in header) != GRID_COLUMNS:
            missing = [c for c in GRID_COLUMNS if c not in header]
            extra = [c for c in header if c not in GRID_COLUMNS]
            raise DataError(f"header does not match the expected columns {list(GRID_COLUMNS)} "
                            f"(missing {missing}, unexpected {extra}, or out of order)",
                            file=name, field="header", row=1)
        rows = list(reader)
    if expected_rows is not None and len(rows) != expected_rows:
        raise DataError(f"{len(rows)} data rows, expected {expected_rows}", file=name)
    subjects = sorted({k[0] for k in trial_keys}) if trial_keys else None
    trials = sorted({k[1] for k in trial_keys}) if trial_keys else None
    order = expected_order(subjects, trials) if (check_order and subjects) else None
    if order is not None and expected_rows is not None and len(order) != len(rows):
        raise DataError(f"{len(rows)} data rows but trials.csv implies {len(order)}", file=name)
    cols: dict[str, list] = {c: [] for c in GRID_COLUMNS}
    seen: set = set()
    for i, rec in enumerate(rows):
        line = i + 2  # 1-based line number in the file (header = line 1)
        if len(rec) != len(GRID_COLUMNS):
            raise DataError(f"{len(rec)} cells, expected {len(GRID_COLUMNS)}", file=name, row=line)
        rec = [c.strip() for c in rec]
        cond, dev, label, hip, knee, subj, trial = rec[:7]
        if cond not in CONDITION_ORDER:
            raise DataError(f"unknown condition {cond!r}", file=name, field="condition", row=line)
        if dev not in DEVICE_ORDER:
            raise DataError(f"unknown device {dev!r}", file=name, field="device", row=line)
        try:
            trial_no = int(trial)
        except ValueError:
            raise DataError(f"{trial!r} is not a trial number", file=name, field="trial", row=line) from None
        if trial_keys is not None and (subj, trial_no, cond) not in trial_keys:
            raise DataError(f"unknown subject/trial {subj}/{trial} for condition {cond} (not in trials.csv)",
                            file=name, field="subject_id", row=line)
        hip_v = _parse_float(hip, name, "hip_limit_nm", line)
        knee_v = _parse_float(knee, name, "knee_limit_nm", line)
        if dev == "none":
            if label != "unassisted":
                raise DataError(f"device none must have label 'unassisted', not {label!r}",
                                file=name, field="label", row=line)
        elif label not in ("ideal",) + TORQUE_LIMITED_LABELS:
            raise DataError(f"unknown label {label!r} (expected ideal or Aa…Ee)", file=name,
                            field="label", row=line)
        if label in ("unassisted", "ideal"):
            for fld, v in (("hip_limit_nm", hip_v), ("knee_limit_nm", knee_v)):
                if not math.isnan(v):
                    raise DataError(f"{label} must have an empty limit, found {v}", file=name,
                                    field=fld, row=line)
        else:
            want_hip, want_knee = label_limits(label)
            if hip_v != want_hip:
                raise DataError(f"label {label} means a hip limit of {want_hip:g} N·m, found {hip!r}",
                                file=name, field="hip_limit_nm", row=line)
            if knee_v != want_knee:
                raise DataError(f"label {label} means a knee limit of {want_knee:g} N·m, found {knee!r}",
                                file=name, field="knee_limit_nm", row=line)
        if order is not None:
            want = order[i]
            if (cond, dev, label, subj, trial_no) != want:
                raise DataError(f"row is {cond}/{dev}/{label}/{subj}/{trial_no} but the source layout "
                                f"expects {'/'.join(map(str, want))} here", file=name, field="label", row=line)
        key = (cond, dev, label, subj, trial_no)
        if key in seen:
            raise DataError(f"duplicate simulation {'/'.join(map(str, key))}", file=name, row=line)
        seen.add(key)
        values = []
        for fld, text in zip(NUMERIC_COLUMNS, rec[7:]):
            v = _parse_float(text, name, fld, line)
            if fld == "metabolic_w_per_kg" and not math.isnan(v) and v <= 0:
                raise DataError(f"metabolic rate must be > 0 W/kg, found {v}", file=name, field=fld, row=line)
            if "power" in fld and not math.isnan(v) and v < 0:
                raise DataError(f"power figures are magnitudes (≥ 0 W/kg), found {v}", file=name,
                                field=fld, row=line)
            values.append(v)
        if dev == "none" and math.isnan(values[0]):
            raise DataError("unassisted metabolic rate is missing", file=name, field="metabolic_w_per_kg",
                            row=line)
        for c, v in zip(GRID_COLUMNS, [cond, dev, label, hip_v, knee_v, subj, trial_no] + values):
            cols[c].append(v)
    if trial_keys is not None:
        configs = {(k[0], k[1], k[2]) for k in seen}
        for cond, dev, label in configs:
            for subj, tr, c in trial_keys:
                if c == cond and (cond, dev, label, subj, tr) not in seen:
                    raise DataError(f"simulation {cond}/{dev}/{label}/{subj}/{tr} is missing", file=name)
    schema = {c: (pl.Utf8 if c in ("condition", "device", "label", "subject_id") else
                  pl.Int64 if c == "trial" else pl.Float64) for c in GRID_COLUMNS}
    return pl.DataFrame(cols, schema=schema).fill_nan(None)


def to_simulations(grid: pl.DataFrame) -> pl.DataFrame:
    """Store ``simulations`` rows (without sim_id/source, with sim_key) from a parsed grid."""
    numeric = list(NUMERIC_COLUMNS)
    never_run = pl.all_horizontal([pl.col(c).is_null() for c in numeric])
    ideal = pl.col("label") == "ideal"
    df = grid.with_columns(
        pl.when(ideal & pl.col("hip_pos_power_w_per_kg").is_null())
        .then(pl.col("hip_abs_power_w_per_kg") - pl.col("hip_neg_power_w_per_kg"))
        .otherwise(pl.col("hip_pos_power_w_per_kg")).alias("hip_pos_power_w_per_kg"),
        pl.when(ideal & pl.col("knee_pos_power_w_per_kg").is_null())
        .then(pl.col("knee_abs_power_w_per_kg") - pl.col("knee_neg_power_w_per_kg"))
        .otherwise(pl.col("knee_pos_power_w_per_kg")).alias("knee_pos_power_w_per_kg"),
        pl.when(never_run).then(pl.lit("not_run")).otherwise(pl.lit("ok")).alias("status"),
    )
    df = df.with_columns([pl.lit(None, dtype=t).alias(c) for c, t in _NULL_SIM_COLUMNS.items()])
    df = df.with_columns(pl.col("trial").cast(pl.Int32))
    return df.with_row_index("sim_key").with_columns(pl.col("sim_key").cast(pl.Int64))


def load_reference_grid(data_dir: str | Path | None = None, expected_rows: int | None = EXPECTED_ROWS,
                        check_order: bool = True) -> pl.DataFrame:
    """Parse, validate and convert ``<data_dir>/reference/grid.csv`` to ``simulations`` rows."""
    ref = default_reference_dir(data_dir)
    keys = _trial_keys(Path(data_dir) if data_dir is not None else None)
    grid = read_grid_csv(ref / "grid.csv", keys, expected_rows=expected_rows, check_order=check_order)
    return to_simulations(grid)


def not_run(simulations: pl.DataFrame) -> pl.DataFrame:
    """The simulations never run in the source (status 'not_run')."""
    return simulations.filter(pl.col("status") == "not_run").select(
        "condition", "device", "label", "subject_id", "trial")


def cross_check_sources(simulations: pl.DataFrame, ref_dir: str | Path, rtol: float = 1e-9) -> list[str]:
    """Compare grid blocks with the verbatim source files named in ``grid_sources.csv``.

    Returns the list of source files checked; raises ``DataError`` (file, field, row of the source)
    on the first mismatch. A source cell is only compared where grid.csv has a value.
    """
    ref_dir = Path(ref_dir)
    listing = ref_dir / "grid_sources.csv"
    if not listing.exists():
        raise DataError("file not found", file=str(listing))
    checked = []
    src = pl.read_csv(listing)
    for r in src.iter_rows(named=True):
        rel = r["source_file"]
        if rel.startswith("(") or rel.startswith("derived"):
            continue
        path = ref_dir / "source" / rel
        if not path.exists():
            raise DataError("source file listed in grid_sources.csv not found", file=str(path))
        values = np.loadtxt(path, delimiter=",", ndmin=1)
        labels = ["unassisted"] if r["labels"] == "unassisted" else (
            ["ideal"] if r["labels"] == "ideal" else list(TORQUE_LIMITED_LABELS))
        block = simulations.filter((pl.col("condition") == r["condition"]) & (pl.col("device") == r["device"])
                                   & pl.col("label").is_in(labels))
        if block.height != values.shape[0]:
            raise DataError(f"{values.shape[0]} rows, grid block has {block.height}", file=str(path))
        col = r["column"]
        grid_vals = block.sort(pl.col("subject_id"), pl.col("trial"),
                               pl.col("label").replace_strict({l: i for i, l in enumerate(labels)},
                                                              return_dtype=pl.Int32))[col]
        gv = grid_vals.cast(pl.Float64).fill_null(np.nan).to_numpy()
        ok = np.isfinite(gv)
        bad = np.flatnonzero(ok & ~np.isclose(values, gv, rtol=rtol, atol=1e-12))
        if bad.size:
            i = int(bad[0])
            raise DataError(f"source value {values[i]!r} differs from grid.csv {gv[i]!r}",
                            file=str(path), field=col, row=i + 1)
        checked.append(rel)
    return checked
