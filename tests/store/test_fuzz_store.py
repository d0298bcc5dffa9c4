"""Seeded fuzz of the store opener and writer (issue 10, item 7): copies of a SYNTHETIC store
(tests/synthetic_store.py) with flipped/zeroed/truncated bytes or SQL-level damage. Opening,
inspecting and verifying must end in a clean one-line StoreError, or in a content equal to the
original, or in a check that reports the damage; a writer over it must refuse (file unchanged) or
keep every previous source. The mutation engine is tests/fuzzing.py."""

from __future__ import annotations

import pytest
from fuzzing import Stats, fuzz_stores
from synthetic_store import build_synthetic_store

SEED = 20261217


@pytest.fixture(scope="module")
def stats(tmp_path_factory):
    good = build_synthetic_store(tmp_path_factory.mktemp("good") / "good.duckdb", extra_sources=("reference",))
    s = Stats()
    fuzz_stores(good, tmp_path_factory.mktemp("fuzz"), 48, SEED, s, write_every=8)
    return s


def test_no_traceback_no_hang_no_silent_change_no_store_lost(stats):
    bad = stats.findings()
    assert not bad, "\n".join(f"{o.kind} {o.target} [{o.mutation}]: {o.detail}" for o in bad[:10])


def test_the_fuzzer_exercises_refusals_and_writes(stats):
    c = stats.counts
    assert len(stats.outcomes) == 54
    assert c["refused"] >= 10 and c["accepted"] >= 10
    assert any(o.target == "store write" and o.kind == "accepted" for o in stats.outcomes)
    assert any(o.target == "store write" and o.kind == "refused" for o in stats.outcomes)
