"""`load_trials(keys=...)` on the real data: the selected trials are identical to the same trials
of the full load (the fit is per column), in the full load's order; unknown keys are one clear
DataError."""

import numpy as np
import pytest

from exopareto.datasets import DataError, bonab2021

FIELDS = ("gait_pct", "hip_flexion_rad", "knee_angle_rad", "hip_flexion_speed_rad_s", "knee_angle_speed_rad_s",
          "hip_moment_nm", "knee_moment_nm")


@pytest.fixture(scope="module")
def full(data_dir):
    return bonab2021.load_trials(data_dir, n_frames=500)


def test_each_trial_alone_equals_the_full_load(full, data_dir):
    # every trial, loaded alone (1 column of 4 raw files), bit for bit
    for t in full:
        (one,) = bonab2021.load_trials(data_dir, n_frames=500, keys=[t.key])
        for f in FIELDS:
            assert np.array_equal(getattr(one, f), getattr(t, f)), (t.key, f)
        assert (one.source, one.notes, one.body_mass_kg, one.toe_off_pct) == (t.source, t.notes, t.body_mass_kg,
                                                                              t.toe_off_pct)


def test_a_selection_keeps_the_full_order(full, data_dir):
    keys = [("14", 3, "loaded"), ("05", 2, "noload"), ("10", 1, "loaded")]
    got = bonab2021.load_trials(data_dir, n_frames=500, keys=keys)
    assert [t.key for t in got] == [t.key for t in full if t.key in keys]


def test_unknown_trial_is_a_data_error(data_dir):
    with pytest.raises(DataError, match=r"trials\.csv.*no trial subject '04' trial 1 condition 'noload'"):
        bonab2021.load_trials(data_dir, keys=[("04", 1, "noload")])
