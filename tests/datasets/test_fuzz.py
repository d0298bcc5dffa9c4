"""Seeded fuzz of the input readers (issue 10, item 7): mutated REAL bonab2021 CSVs (trials.csv and
the raw files) and a real trial written as OpenSim .mot/.sto. Every case must end in a clean
one-line DataError or in outputs inside the documented ranges (docs/data.md): no traceback, no
hang, no silent acceptance. The mutation engine is tests/fuzzing.py."""

from __future__ import annotations

import pytest
from fuzzing import Stats, fuzz_data_files, fuzz_opensim

SEED = 20261217


@pytest.fixture(scope="module")
def stats(tmp_path_factory, data_dir):
    s = Stats()
    work = tmp_path_factory.mktemp("fuzz")
    fuzz_data_files(data_dir, work / "data", 100, SEED, s)
    fuzz_opensim(data_dir, work / "opensim", 100, SEED + 1, s)
    return s


def test_no_traceback_no_hang_no_silent_acceptance(stats):
    bad = stats.findings()
    assert not bad, "\n".join(f"{o.kind} {o.target} [{o.mutation}]: {o.detail}" for o in bad[:10])


def test_the_fuzzer_exercises_both_outcomes(stats):
    c = stats.counts
    assert len(stats.outcomes) == 200
    assert c["refused"] >= 50 and c["accepted"] >= 20   # not a fuzzer that only breaks the header
    targets = {o.target for o in stats.outcomes}
    assert {"trials.csv", "ik.mot", "id.sto", "trial_from_opensim()"} <= targets
    assert any(t.startswith("raw/") for t in targets)
