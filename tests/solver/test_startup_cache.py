"""Start-up caches (solver/cache.py) and the other start-up shortcuts of `solver run`.

The GRF template cache is exercised on a copy of the real OpenSim Gait10dof18musc ExternalLoads
files (../shared/datasets) in a temporary folder, with the cache in another ($EXOPARETO_CACHE_DIR):
the cached template is bit-identical to the freshly derived one, and any change of the files (a
corrected force value, an edited xml) is picked up on the next call.
"""

import dataclasses
import importlib.metadata
import shutil

import numpy as np
import pytest

from exopareto.datasets import grf as grf_data
from exopareto.solver import cache, reactions


@pytest.fixture()
def cache_dir(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("EXOPARETO_CACHE_DIR", str(d))
    monkeypatch.delenv("EXOPARETO_CACHE", raising=False)
    return d


@pytest.fixture()
def loads(tmp_path):
    """A copy of the shared GRF ExternalLoads .xml and the .mot it names."""
    src = grf_data.default_template_path()
    if not src.is_file():
        pytest.skip(f"shared GRF template not found: {src}")
    dst = tmp_path / "grf"
    shutil.copytree(src.parent, dst)
    return dst / src.name


def _assert_same(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert x == y, f.name


def _mot(xml):
    (f,) = {e.data_file for e in grf_data.read_external_loads(xml)}
    return f


def test_template_cached_bit_identical(cache_dir, loads):
    fresh = grf_data.grf_template(loads)
    first = cache.grf_template(loads)
    path = cache.grf_template_cache_path(loads)
    assert path.is_file() and path.parent == cache_dir / "grf"
    stamp = path.stat().st_mtime_ns
    second = cache.grf_template(loads)            # from the cache file, not re-derived
    assert path.stat().st_mtime_ns == stamp
    _assert_same(first, fresh)
    _assert_same(second, fresh)


def test_template_cache_follows_a_corrected_data_file(cache_dir, loads):
    before = cache.grf_template(loads)
    mot = _mot(loads)
    lines = mot.read_text().splitlines()
    # the data file is corrected between sessions: every force sample of one row ×1.5 (time kept)
    labels_at = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1
    k = labels_at + 1 + (len(lines) - labels_at) // 3
    cells = lines[k].split()
    lines[k] = "\t".join([cells[0]] + [repr(float(c) * 1.5) for c in cells[1:]])
    mot.write_text("\n".join(lines) + "\n")
    after = cache.grf_template(loads)
    _assert_same(after, grf_data.grf_template(loads))   # = derived from the corrected file
    assert not np.array_equal(after.grf_bw, before.grf_bw) or after.body_weight_n != before.body_weight_n
    _assert_same(cache.grf_template(loads), after)      # and cached again


def test_template_cache_follows_an_edited_xml(cache_dir, loads):
    right = cache.grf_template(loads)
    # the xml alone is corrected (the feet swapped; the same .mot): the right foot's template is the
    # other force column now
    text = loads.read_text()
    assert "<applied_to_body>calcn_r<" in text and "<applied_to_body>calcn_l<" in text
    loads.write_text(text.replace("calcn_r<", "calcn_X<").replace("calcn_l<", "calcn_r<").replace("calcn_X<", "calcn_l<"))
    swapped = cache.grf_template(loads)
    _assert_same(swapped, grf_data.grf_template(loads))
    assert not np.array_equal(swapped.grf_bw, right.grf_bw)
    loads.write_text(text)
    mot = _mot(loads)
    renamed = mot.with_name("renamed_" + mot.name)
    shutil.copy(mot, renamed)
    loads.write_text(loads.read_text().replace(mot.name, renamed.name))
    mot.unlink()                     # the old data file is gone: a stale cache would not notice
    got = cache.grf_template(loads)
    _assert_same(got, grf_data.grf_template(loads))
    # a missing data file is the importer's own error, not a stale cached template
    renamed.unlink()
    with pytest.raises(grf_data.DataError, match="not found"):
        cache.grf_template(loads)


@pytest.mark.parametrize("damage", ["garbage", "truncated", "other-key", "wrong-shape"])
def test_damaged_template_cache_is_rederived(cache_dir, loads, damage):
    good = cache.grf_template(loads)
    path = cache.grf_template_cache_path(loads)
    text = path.read_text()
    if damage == "garbage":
        path.write_bytes(b"\x00\xff not json")
    elif damage == "truncated":
        path.write_text(text[: len(text) // 2])
    elif damage == "other-key":
        path.write_text(text.replace('"key": "', '"key": "0', 1))
    else:
        path.write_text(text.replace('"s": {"array": [', '"s": {"array": [0.5, ', 1))
    _assert_same(cache.grf_template(loads), good)
    assert path.read_text() == text                     # rewritten


def test_caches_can_be_switched_off(cache_dir, loads, monkeypatch):
    monkeypatch.setenv("EXOPARETO_CACHE", "0")
    _assert_same(cache.grf_template(loads), grf_data.grf_template(loads))
    assert not (cache_dir / "grf").exists()


def test_default_template_goes_through_the_cache(cache_dir, monkeypatch):
    monkeypatch.setattr(reactions, "_TEMPLATE", {})
    tpl = reactions.default_template()
    _assert_same(tpl, grf_data.grf_template(grf_data.default_template_path()))
    assert cache.grf_template_cache_path(str(grf_data.default_template_path())).is_file()


@pytest.mark.parametrize("name", ["myo-sim", "mujoco", "numpy", "platformdirs"])
def test_package_version_without_importlib_metadata_agrees(name):
    from exopareto.solver.model import _package_version

    _package_version.cache_clear()
    assert _package_version(name) == importlib.metadata.version(name)
    assert _package_version("no-such-distribution-xyz") == "unknown"
