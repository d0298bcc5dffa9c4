"""The solver's fast paths (issue 11) compute the same numbers as the plain formulations they
replace, on the real data: configurations solved at once vs frames tiled per configuration,
metabolics broadcast over configurations vs tiled arrays, shared-value transcendentals, one MuJoCo
pass for geometry and paths vs two, the background store writer's failure handling, and one BLAS
thread in build workers."""

import numpy as np
import pytest

from exopareto.datasets import bonab2021
from exopareto.solver import build, metabolics, static_opt
from exopareto.solver.grid import standard_grid
from exopareto.solver.model import DEFAULT_VARIANT, get_model
from exopareto.solver.simulate import (SolverOptions, _control_bounds, coordinate_arrays, coordinate_maps,
                                       muscle_parameters, trial_for_variant, trial_geometry)

KEY = ("12", 1, "loaded")


@pytest.fixture(scope="module")
def trial(data_dir):
    (t,) = bonab2021.load_trials(data_dir, n_frames=500, keys=[KEY])
    return trial_for_variant(t, DEFAULT_VARIANT)


def _moments_and_maps(trial, configs):
    """Net moments (n, j) of the default variant's solved coordinates and the configurations' maps
    (c, 2, j) about them, with their bounds (c, 2)."""
    dofs = get_model(DEFAULT_VARIANT).dofs
    maps, bounds, _ = _control_bounds(configs, 1000.0)
    return coordinate_arrays(trial, dofs)[2], coordinate_maps(maps, dofs), bounds


@pytest.fixture(scope="module")
def geometry(trial):
    return trial_geometry(trial, joint_reactions=False)


def test_solve_configurations_equals_tiled_solve_frames(trial, geometry):
    """Every (configuration, frame) QP solved by solve_configurations equals solve_frames on the
    frame arrays repeated per configuration — the unique optimum, to round-off — and every frame
    converges within a handful of Newton iterations (the line search on φ')."""
    geo = geometry.geo
    configs = standard_grid()[:20]
    M, maps, bounds = _moments_and_maps(trial, configs)
    c, n = len(configs), trial.n_frames
    fast = static_opt.solve_configurations(geo.moment_arm_m, geo.active_force_n, geo.passive_force_n, M, maps, bounds)

    def tile(a):
        return np.broadcast_to(a[None], (c,) + a.shape).reshape((c * n,) + a.shape[1:])

    plain = static_opt.solve_frames(tile(geo.moment_arm_m), tile(geo.active_force_n), tile(geo.passive_force_n),
                                    tile(M), np.repeat(maps, n, 0), np.repeat(bounds, n, 0))
    assert fast.converged.all() and plain.converged.all()
    assert fast.residual_nm.max() < 1e-9
    assert np.abs(fast.activation - plain.activation).max() < 1e-12
    assert np.abs(fast.control - plain.control).max() < 1e-12
    assert fast.iterations.max() <= 10
    # bounds respected exactly
    assert fast.activation.min() >= 0.01 and fast.activation.max() <= 1.0
    assert np.all(np.abs(fast.control) <= np.repeat(bounds, n, 0) + 1e-15)


def test_metabolics_broadcast_equals_tiled_arrays(trial, geometry):
    """Per-frame inputs (n, m) broadcast against activations (c, n, m) give the rates of the same
    inputs tiled to (c·n, m), bit for bit in the total; passing the activation array as the
    excitation too (static mode) equals passing a copy."""
    geo = geometry.geo
    params = muscle_parameters()
    rng = np.random.default_rng(0)       # synthetic activations on the real geometry (not solver output)
    c, n, m = 3, trial.n_frames, geo.active_force_n.shape[1]
    act = np.where(rng.random((c, n, m)) < 0.8, 0.01, rng.uniform(0.01, 1.0, (c, n, m)))
    force = act * geo.active_force_n[None] + geo.passive_force_n[None]
    l0 = params.optimal_fiber_length_m
    f_l = geometry.iso_active_force_n / params.max_isometric_force_n
    common = dict(max_isometric_force_n=params.max_isometric_force_n, optimal_fiber_length_m=l0,
                  muscle_mass_kg=params.mass_kg, slow_twitch_fraction=params.slow_twitch_fraction)
    fast = metabolics.umberger2010_rates(
        act, act, geo.norm_fiber_length[None], (geo.norm_fiber_velocity * l0)[None],
        act * geo.active_force_n[None], force, active_force_length_multiplier=f_l[None], **common)

    def tile(a):
        return np.broadcast_to(a, (c, n, m)).reshape(c * n, m)

    plain = metabolics.umberger2010_rates(
        tile(act).copy(), tile(act), tile(geo.norm_fiber_length), tile(geo.norm_fiber_velocity * l0),
        tile(act * geo.active_force_n[None]), tile(force), active_force_length_multiplier=tile(f_l), **common)
    assert fast.total_w.shape == (c, n, m)
    assert np.array_equal(fast.total_w.reshape(c * n, m), plain.total_w)
    heat = fast.activation_maintenance_w + fast.shortening_w + fast.minimum_heat_adjustment_w
    np.testing.assert_allclose(fast.total_w, heat + fast.mechanical_work_w, rtol=1e-12, atol=1e-12)


def test_shared_value_transcendentals_equal_the_plain_function():
    """_elementwise(f, x) == f(x) exactly, whatever the share of the most common value (synthetic)."""
    rng = np.random.default_rng(1)
    for share in (0.0, 0.3, 0.6, 0.95, 1.0):
        x = np.where(rng.random((40, 300)) < share, 0.01, rng.uniform(0.0, 1.0, (40, 300)))
        for f in (lambda v: v ** 0.6, lambda v: np.tan(0.25 * np.pi * v)):
            assert np.array_equal(metabolics._elementwise(f, x), f(x))


def test_bhargava_half_angle_form_equals_the_probe_formula():
    """r/(r + (1 − r) tan(πu/4)) is the probe's r sin x/(r sin x + (1 − r)(1 − cos x)), x = πu/2."""
    u = np.linspace(1e-6, 1.0, 2001)[:, None]
    r0 = np.array([0.0, 0.2, 0.5, 0.9, 1.0])
    x = 0.5 * np.pi * u
    probe = r0 * np.sin(x) / (r0 * np.sin(x) + (1 - r0) * (1 - np.cos(x)))
    ours = r0 / (r0 + (1 - r0) * np.tan(0.5 * x))
    np.testing.assert_allclose(ours, probe, rtol=1e-9, atol=1e-12)


def test_one_mujoco_pass_equals_geometry_then_paths(trial):
    """geometry_and_paths (one kinematics + tendon pass per frame) returns exactly geometry(),
    path_geometry() and the zero-velocity muscle forces computed separately."""
    model = get_model("sagittal_hk")
    args = (trial.hip_flexion_rad, trial.knee_angle_rad, trial.hip_flexion_speed_rad_s, trial.knee_angle_speed_rad_s)
    geo, paths, iso = model.geometry_and_paths(*args)
    geo2 = model.geometry(*args)
    assert np.array_equal(iso, model.muscle_forces(geo2.length_m, np.zeros_like(geo2.length_m))[0])
    paths2 = model.path_geometry(trial.hip_flexion_rad, trial.knee_angle_rad)
    for f in ("length_m", "moment_arm_m", "active_force_n", "passive_force_n", "norm_fiber_velocity"):
        assert np.array_equal(getattr(geo, f), getattr(geo2, f)), f
    for f in ("com_m", "rotation", "point_m", "point_body", "n_points"):
        assert np.array_equal(getattr(paths, f), getattr(paths2, f)), f


def test_writer_thread_failure_leaves_the_previous_store(tmp_path, data_dir, monkeypatch):
    """An error while the background writer appends a batch ends the build with that error; the
    previous store is byte-identical and no temporary file is left."""
    opts = SolverOptions(n_frames=100)
    db = tmp_path / "s.duckdb"
    build.build_db(db, data_dir, options=opts, trial_filter=lambda t: t.key == KEY)
    before = db.read_bytes()
    calls = []
    real = build.store.append_simulations

    def flaky(*a, **k):
        calls.append(1)
        if len(calls) == 2:
            raise OSError("simulated disk error in the writer thread")
        return real(*a, **k)

    monkeypatch.setattr(build.store, "append_simulations", flaky)
    with pytest.raises(OSError, match="simulated disk error"):
        build.build_db(db, data_dir, options=opts, write_batch=20,
                       trial_filter=lambda t: t.key in (KEY, ("05", 1, "noload")))
    assert len(calls) == 2
    assert db.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.duckdb"]


def _blas_threads() -> list[int]:
    from threadpoolctl import threadpool_info

    return [i["num_threads"] for i in threadpool_info() if i.get("user_api") == "blas"]


def test_pool_workers_use_one_blas_thread():
    """Build workers run one per core: each limits BLAS to one thread (no oversubscription)."""
    with build.worker_pool(1) as pool:
        threads = pool.submit(_blas_threads).result()
    assert threads and all(t == 1 for t in threads)


def _niceness() -> int:
    import os

    return os.nice(0)


@pytest.mark.skipif(not hasattr(__import__("os"), "nice"), reason="POSIX niceness")
def test_pool_workers_run_below_the_writer(monkeypatch):
    """Workers are niced by WORKER_NICE (so the main process's writer thread keeps up), or by
    EXOPARETO_WORKER_NICE; a negative or non-integer value is refused with its name."""
    import os

    base = os.nice(0)
    with build.worker_pool(1) as pool:
        assert pool.submit(_niceness).result() == min(19, base + build.WORKER_NICE)
    monkeypatch.setenv("EXOPARETO_WORKER_NICE", "0")
    with build.worker_pool(1) as pool:
        assert pool.submit(_niceness).result() == base
    assert os.nice(0) == base                      # the main process keeps its priority
    for bad in ("-5", "ten"):
        monkeypatch.setenv("EXOPARETO_WORKER_NICE", bad)
        with pytest.raises(ValueError, match="EXOPARETO_WORKER_NICE"):
            build.worker_nice()


def test_reference_shortcut_equals_solving_every_frame(trial, geometry):
    """Frames of torque-limited configurations whose bound does not bind in the map's reference
    solution are copied, not iterated: the result equals solving every frame (the unique optimum),
    most limited frames are copied on the real trial, and it is the same whichever configurations
    are solved together (different chunkings, one cache: equal to round-off, ~1e-15 — numpy's
    reductions may sum in another order for another batch width)."""
    geo = geometry.geo
    configs = standard_grid()
    M, maps, bounds = _moments_and_maps(trial, configs)
    args = (geo.moment_arm_m, geo.active_force_n, geo.passive_force_n, M)
    plain = static_opt.solve_configurations(*args, maps, bounds)
    cache: dict = {}
    fast = static_opt.solve_configurations(*args, maps, bounds, references=cache)
    assert len(cache) == 2                       # one reference per distinct map (identity, bi)
    assert fast.converged.all() and fast.residual_nm.max() < 1e-9
    assert np.abs(fast.activation - plain.activation).max() < 1e-9
    assert np.abs(fast.control - plain.control).max() < 1e-9
    limited = np.array([c.hip_limit_nm is not None for c in configs])
    copied = (fast.iterations.reshape(len(configs), -1) == 0)[limited]
    assert copied.mean() > 0.3                   # the shortcut is used (≈ 60 % here)
    parts = [static_opt.solve_configurations(*args, maps[i:i + 7], bounds[i:i + 7], references=cache)
             for i in range(0, len(configs), 7)]
    assert np.abs(np.concatenate([p.activation for p in parts]) - fast.activation).max() < 1e-12
    assert np.abs(np.concatenate([p.control for p in parts]) - fast.control).max() < 1e-12
    assert np.array_equal(np.concatenate([p.iterations for p in parts]) == 0, fast.iterations == 0)


_FAULTS_SCRIPT = """
import json, resource, numpy as np
from exopareto.solver import build

def faults():  # minor page faults of 50 allocations of a 1 MiB array, each freed at once
    r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(50):
        a = np.ones(1 << 17)
        del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0

before = faults()
relaxed = build.relax_malloc_trimming()
faults()
print(json.dumps([before, relaxed, faults()]))
"""


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="glibc mallopt")
@pytest.mark.parametrize("opt_out", [False, True])
def test_dask_worker_malloc_trimming_is_relaxed(opt_out):
    """In a process with Dask's MALLOC_TRIM_THRESHOLD_=65536, every 1 MiB array is a fresh mmap
    (256 pages faulted in, unmapped on release); after relax_malloc_trimming the heap is reused
    (no faults). EXOPARETO_RELAX_MALLOC=0 keeps the cluster's setting."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, MALLOC_TRIM_THRESHOLD_="65536")
    env.pop("EXOPARETO_RELAX_MALLOC", None)
    if opt_out:
        env["EXOPARETO_RELAX_MALLOC"] = "0"
    out = subprocess.run([sys.executable, "-c", _FAULTS_SCRIPT], env=env, capture_output=True, text=True,
                         check=True).stdout
    before, relaxed, after = json.loads(out.strip().splitlines()[-1])
    assert before >= 50 * 200                      # ~256 faults per MiB: mmap'd afresh each time
    if opt_out:
        assert not relaxed and after >= 50 * 200
    else:
        assert relaxed and after <= 50 * 5


def test_malloc_trimming_left_alone_outside_dask(monkeypatch):
    """The local pool's workers (no MALLOC_TRIM_THRESHOLD_) are not touched."""
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    monkeypatch.setattr(build, "_MALLOC_RELAXED", False)
    assert build.relax_malloc_trimming() is False
