"""Import an externally computed grid (the reference study's CMC results) into the store.

Reads ``reference/grid.csv`` of the bonab2021 data (:mod:`exopareto.datasets.reference`),
validates it, cross-checks it against the verbatim source files and writes it under source
'reference' through :func:`exopareto.store.atomic_store` (the previous store is kept intact on any
error; other sources are carried over). Never mixed into the solver's own results.
"""

from __future__ import annotations

from pathlib import Path

REFERENCE_SOURCE = "reference"


def import_reference(data_dir: str | Path | None, db_path: str | Path, cross_check: bool = True, *,
                     force: bool = False) -> dict:
    """Import the reference grid into ``db_path``; return a summary dict (counts, not-run, checksum)."""
    import polars as pl

    from exopareto.datasets import reference as ref
    from exopareto.datasets.bonab2021 import default_data_dir, load_trial_table
    from exopareto.store import atomic_store, replace_source, upsert_trials

    data = Path(data_dir) if data_dir is not None else Path(default_data_dir())
    ref_dir = data / "reference"
    sims = ref.load_reference_grid(data)
    checked = ref.cross_check_sources(sims, ref_dir) if cross_check else []
    trials = load_trial_table(data)
    missing = ref.not_run(sims)
    never = [f"{r['condition']}/{r['device']}/{r['label']}/{r['subject_id']}/{r['trial']}"
             for r in missing.iter_rows(named=True)]
    null_cols = {c: int(sims[c].null_count()) for c in ref.NUMERIC_COLUMNS if sims[c].null_count()}
    provenance = {
        "data_source": str(ref_dir / "grid.csv"),
        "data_checksum_sha256": ref.file_sha256(ref_dir / "grid.csv"),
        "importer": "exopareto.datasets.reference",
        "model_variant": "reference study: OpenSim CMC, Rajagopal-based 80-muscle 3-D model, "
                         "Umberger/Uchida metabolics (Bonab et al. 2021)",
        "notes": ref.KNOWN_NOLOAD_INCONSISTENCY,
        "derived_at_import": "ideal devices: {hip,knee}_pos_power = abs - neg (identity mean|P| = p+ + p-)",
        "not_run": never,
        "cross_checked_source_files": len(checked),
        "profiles": "none (the reference grid has scalars only)",
    }
    with atomic_store(db_path, replacing_source=REFERENCE_SOURCE, force=force) as con:
        upsert_trials(con, trials)
        n = replace_source(con, REFERENCE_SOURCE, sims.drop("condition_order", strict=False),
                           provenance=provenance)
    counts = (sims.group_by("condition", "device").agg(pl.len().alias("n"),
                                                      (pl.col("status") == "not_run").sum().alias("not_run"))
              .sort("condition", "device"))
    return {
        "db": str(db_path), "source": REFERENCE_SOURCE, "simulations": n,
        "not_run": never, "counts": [dict(r) for r in counts.iter_rows(named=True)],
        "null_cells": null_cols, "checksum_sha256": provenance["data_checksum_sha256"],
        "cross_checked_source_files": len(checked),
    }
