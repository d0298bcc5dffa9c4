"""The DuckDB store: schema, views with the contract columns of docs/store.md#views, atomic replacement. Rows are small
synthetic frames made in the test; the real grids are stored in test_solver_real.py and the
reference-import tests."""

import duckdb
import polars as pl
import pytest

from exopareto import store

V_SIM = ["source", "subject_id", "trial", "condition", "device", "label", "hip_limit_nm", "knee_limit_nm",
         "metabolic_w_per_kg", "metabolic_reduction_pct", "hip_abs_power_w_per_kg", "knee_abs_power_w_per_kg",
         "hip_pos_power_w_per_kg", "knee_pos_power_w_per_kg", "hip_neg_power_w_per_kg", "knee_neg_power_w_per_kg",
         "hip_max_pos_power_w_per_kg", "knee_max_pos_power_w_per_kg", "hip_peak_torque_nm", "knee_peak_torque_nm",
         "reserve_rms_nm", "status"]
V_PROF = ["source", "subject_id", "trial", "condition", "device", "label", "gait_pct", "hip_torque_nm",
          "knee_torque_nm", "hip_speed_rad_s", "knee_speed_rad_s", "hip_power_w", "knee_power_w"]


def _sims():
    return pl.DataFrame({
        "sim_key": [0, 1], "subject_id": ["05", "05"], "trial": [1, 1], "condition": ["noload", "noload"],
        "device": ["none", "mono"], "label": ["unassisted", "Cb"], "hip_limit_nm": [None, 50.0],
        "knee_limit_nm": [None, 60.0], "metabolic_w_per_kg": [4.0, 3.0], "status": ["ok", "ok"],
    })


def test_views_have_the_contract_columns(tmp_path):
    db = tmp_path / "s.duckdb"
    with store.atomic_store(db) as con:
        store.replace_source(con, "exopareto", _sims(),
                             pl.DataFrame({"sim_key": [1, 1], "gait_pct": [0.0, 1.0], "hip_torque_nm": [1.0, 2.0]}))
    con = duckdb.connect(str(db), read_only=True)
    cols = [r[0] for r in con.execute("DESCRIBE v_simulations").fetchall()]
    assert cols[:len(V_SIM)] == V_SIM
    cols = [r[0] for r in con.execute("DESCRIBE v_profiles").fetchall()]
    assert cols[:len(V_PROF)] == V_PROF
    red = con.execute("SELECT metabolic_reduction_pct FROM v_simulations WHERE label='Cb'").fetchone()[0]
    assert red == pytest.approx(25.0)   # 100·(4 − 3)/4
    for v in ("v_config_summary", "v_pareto_default", "v_unassisted", "v_muscle_activations",
              "v_reduction_vs_reference"):
        con.execute(f"SELECT * FROM {v}").fetchall()
    assert store.read_schema_version(db) == store.SCHEMA_VERSION
    con.close()


def test_failed_update_leaves_previous_store_intact(tmp_path):
    db = tmp_path / "s.duckdb"
    with store.atomic_store(db) as con:
        store.replace_source(con, "reference", _sims())
    before = db.read_bytes()
    with pytest.raises(RuntimeError):
        with store.atomic_store(db) as con:
            store.replace_source(con, "reference", _sims().with_columns(pl.col("metabolic_w_per_kg") * 2))
            assert store.is_being_rebuilt(db)
            raise RuntimeError("interrupted")
    assert db.read_bytes() == before
    assert not store.is_being_rebuilt(db)
    assert not list(tmp_path.glob(".*tmp*"))


def test_sources_are_kept_and_replacement_is_idempotent(tmp_path):
    db = tmp_path / "s.duckdb"
    for _ in range(2):
        with store.atomic_store(db) as con:
            store.replace_source(con, "reference", _sims())
        with store.atomic_store(db) as con:
            store.replace_source(con, "exopareto", _sims())
    info = store.store_info(db)
    assert info["simulations"]["reference"]["noload"] == {"mono": 1, "none": 1}
    assert info["simulations"]["exopareto"]["noload"] == {"mono": 1, "none": 1}


def test_open_read_only_errors(tmp_path):
    with pytest.raises(store.StoreError, match="does not exist"):
        store.open_read_only(tmp_path / "missing.duckdb")
    duckdb.connect(str(tmp_path / "empty.duckdb")).close()
    with pytest.raises(store.StoreError, match="no exopareto schema"):
        store.open_read_only(tmp_path / "empty.duckdb")
    db = tmp_path / "old.duckdb"
    with store.atomic_store(db) as con:
        con.execute("UPDATE schema_info SET value = '0' WHERE key = 'schema_version'")
    with pytest.raises(store.StoreError, match="schema version 0"):
        store.open_read_only(db)


V_REACT = ["source", "subject_id", "trial", "condition", "device", "label", "gait_pct", "joint", "direction",
           "force_n", "force_bw", "muscle_force_n"]
V_REACT_PEAKS = ["source", "subject_id", "trial", "condition", "device", "label", "joint", "direction", "phase",
                 "peak_n", "peak_bw", "change_pct_vs_unassisted"]


def test_reaction_views_contract_and_change_vs_unassisted(tmp_path):
    """SYNTHETIC rows (made up here): the reaction views' contract columns, the unpivot of the wide
    profile table, BW = body mass × 9.81, % change vs the unassisted peak, and that rebuilding one
    source keeps another source's reaction rows."""
    db = tmp_path / "s.duckdb"
    prof = {"sim_key": [0, 1], "gait_pct": [0.0, 0.0]}
    for j in ("hip", "knee", "patellofemoral"):
        for d in ("anterior_posterior", "proximal_distal", "medial_lateral"):
            prof[f"{j}_{d}_n"] = [1000.0, 500.0]
            prof[f"{j}_{d}_muscle_n"] = [800.0, 300.0]
    peaks = pl.DataFrame({"sim_key": [0, 1], "joint": ["knee", "knee"], "direction": ["proximal_distal"] * 2,
                          "phase": ["cycle", "cycle"], "peak_n": [2000.0, 1500.0], "peak_signed_n": [2000.0, 1500.0],
                          "peak_gait_pct": [15.0, 16.0], "muscle_peak_n": [1500.0, 1000.0]})
    trials = pl.DataFrame({"subject_id": ["05"], "trial": [1], "condition": ["noload"], "body_mass_kg": [100.0]})
    for src in ("other", "exopareto"):
        with store.atomic_store(db) as con:
            store.upsert_trials(con, trials)
            store.replace_source(con, src, _sims(), reaction_profiles=pl.DataFrame(prof), reaction_peaks=peaks)
    con = duckdb.connect(str(db), read_only=True)
    cols = [r[0] for r in con.execute("DESCRIBE v_joint_reactions").fetchall()]
    assert cols[:len(V_REACT)] == V_REACT
    cols = [r[0] for r in con.execute("DESCRIBE v_joint_reaction_peaks").fetchall()]
    assert cols[:len(V_REACT_PEAKS)] == V_REACT_PEAKS
    rows = con.execute("SELECT joint, direction, force_n, force_bw, muscle_force_n, intersegmental_force_n "
                       "FROM v_joint_reactions WHERE source = 'exopareto' AND device = 'none' ORDER BY ALL").fetchall()
    assert len(rows) == 9 and {r[0] for r in rows} == {"hip", "knee", "patellofemoral"}
    assert {r[1] for r in rows} == {"anterior_posterior", "proximal_distal", "medial_lateral"}
    for r in rows:
        assert r[2] == 1000.0 and r[3] == pytest.approx(1000.0 / (100.0 * 9.81)) and r[4] == 800.0 and r[5] == 200.0
    ch = con.execute("SELECT device, change_pct_vs_unassisted, peak_bw FROM v_joint_reaction_peaks "
                     "WHERE source = 'exopareto' ORDER BY device").fetchall()
    assert ch[0][0] == "mono" and ch[0][1] == pytest.approx(-25.0) and ch[1][1] == pytest.approx(0.0)
    assert ch[1][2] == pytest.approx(2000.0 / 981.0)
    assert con.execute("SELECT count(*) FROM v_joint_reactions WHERE source = 'other'").fetchone()[0] == 18
    con.close()
