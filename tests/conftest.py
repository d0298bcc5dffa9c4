"""Shared fixtures of the test suite (every test file takes them from here, never from another).

Real data is read from ``../shared/datasets/bonab2021`` beside the repository, or
``$EXOPARETO_DATA``; tests that need it skip with a clear reason when it is absent.
Synthetic stores come from ``tests/synthetic_store.py`` (made-up numbers, said so there).
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA_DIR = Path(os.environ.get("EXOPARETO_DATA", REPO.parent / "shared/datasets/bonab2021"))


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The real bonab2021 data folder (skips when it is not there)."""
    if not (DATA_DIR / "trials.csv").exists():
        pytest.skip(f"bonab2021 data not found under {DATA_DIR} (set EXOPARETO_DATA)")
    return DATA_DIR


@pytest.fixture(scope="session")
def reference_db(tmp_path_factory, data_dir) -> Path:
    """Real data: the reference grid imported once with `solver import-reference` (no profiles).

    Shared by the whole session: tests must only read it.
    """
    if not (data_dir / "reference" / "grid.csv").exists():
        pytest.skip(f"reference grid not found under {data_dir}")
    from exopareto.solver.reference_import import import_reference

    db = tmp_path_factory.mktemp("ref") / "reference.duckdb"
    import_reference(data_dir, db, cross_check=False)
    return db


@pytest.fixture(scope="session")
def synthetic_db(tmp_path_factory) -> Path:
    """SYNTHETIC: a store with profiles (source 'exopareto') and a second source without profiles."""
    from synthetic_store import build_synthetic_store

    return build_synthetic_store(tmp_path_factory.mktemp("store") / "synthetic.duckdb",
                                 extra_sources=("reference",))


@pytest.fixture(scope="session")
def small_real_db(tmp_path_factory, data_dir) -> Path:
    """Real data: `solver build-db` on trial 05/1 (noload and loaded), the full default grid of 53
    configurations each (106 simulations, with profiles and joint reactions). Tests only read it."""
    from exopareto.solver.build import build_db

    db = tmp_path_factory.mktemp("small") / "small.duckdb"
    build_db(db, data_dir, trial_filter=lambda t: t.subject_id == "05" and t.trial == 1)
    return db
