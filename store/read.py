"""Reading a store: the small read API the calculator and the app use (views only).

Every query of a store's content outside ``exopareto.store`` goes through these functions; they
read the public views of docs/store.md (``v_simulations``, ``v_profiles``) plus the store's own
bookkeeping (trials' toe-off, provenance), so callers never touch base tables.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Sequence

import duckdb
import polars as pl

from .schema import SCHEMA_VERSION, StoreError, read_schema_version


def open_read_only(db_path: Path | str) -> duckdb.DuckDBPyConnection:
    """Open an existing store for reading, checking that it exists and has this schema version."""
    p = Path(db_path)
    if not p.exists():
        raise StoreError(f"store {p} does not exist; build it with `solver build-db --db {p}` "
                         f"or import the reference grid with `solver import-reference --db {p}`")
    version = read_schema_version(p)
    if version is None:
        raise StoreError(f"store {p} has no exopareto schema (empty or not an exopareto store)")
    if version != SCHEMA_VERSION:
        raise StoreError(f"store {p} has schema version {version}, this exopareto reads version "
                         f"{SCHEMA_VERSION}; rebuild it with `solver build-db --db {p}`")
    return duckdb.connect(str(p), read_only=True)


def store_info(db_path: Path | str) -> dict:
    """Schema version, counts per source/condition/device and provenance, as a JSON-able dict."""
    con = open_read_only(db_path)
    try:
        counts = con.execute(
            "SELECT source, condition, device, count(*) FROM simulations "
            "GROUP BY ALL ORDER BY ALL").fetchall()
        prov = con.execute("SELECT source, key, value FROM provenance ORDER BY ALL").fetchall()
        n_prof = con.execute("SELECT count(*) FROM profiles").fetchall()[0][0]
        n_act = con.execute("SELECT count(*) FROM muscle_activations").fetchall()[0][0]
    finally:
        con.close()
    out: dict = {"db": str(db_path), "schema_version": SCHEMA_VERSION, "simulations": {},
                 "profile_rows": n_prof, "muscle_activation_rows": n_act, "provenance": {}}
    for source, cond, dev, n in counts:
        out["simulations"].setdefault(source, {}).setdefault(cond, {})[dev] = n
    for source, key, value in prov:
        try:
            value = json.loads(value)
        except (TypeError, ValueError):
            pass
        out["provenance"].setdefault(source, {})[key] = value
    return out


def _frame(con: duckdb.DuckDBPyConnection, sql: str, params: list | None = None) -> pl.DataFrame:
    return con.sql(sql, params=params or None).pl()


def list_sources(db_path: Path | str) -> list[str]:
    """Sources present in a store (``v_simulations.source``), sorted."""
    con = open_read_only(db_path)
    try:
        return [r[0] for r in con.execute("SELECT DISTINCT source FROM v_simulations ORDER BY 1").fetchall()]
    finally:
        con.close()


def read_simulations(db_path: Path | str, source: str, columns: Sequence[str]) -> pl.DataFrame:
    """Rows of ``v_simulations`` for one source, the given columns (docs/store.md for units).

    Raises :class:`ValueError` naming the sources present when ``source`` has no simulations.
    """
    con = open_read_only(db_path)
    try:
        sims = _frame(con, f"SELECT {', '.join(columns)} FROM v_simulations WHERE source = ?", [source])
        if sims.height == 0:
            have = [r[0] for r in con.execute("SELECT DISTINCT source FROM v_simulations ORDER BY 1").fetchall()]
            raise ValueError(f"source: {source!r} has no simulations in store {db_path} "
                             f"(sources present: {have or 'none'})")
        return sims
    finally:
        con.close()


def source_summary(db_path: Path | str, source: str) -> tuple[bool, dict[str, str]]:
    """Whether ``source`` has gait-cycle profiles in ``v_profiles``, and its provenance (key → text)."""
    con = open_read_only(db_path)
    try:
        n_prof = con.execute("SELECT count(*) FROM (SELECT 1 FROM v_profiles WHERE source = ? LIMIT 1)",
                             [source]).fetchone()[0]
        prov = dict(con.execute("SELECT key, value FROM provenance WHERE source = ?", [source]).fetchall())
    finally:
        con.close()
    return n_prof > 0, prov


def read_profiles(db_path: Path | str, source: str, condition: str, device: str, label: str,
                  quantities: Sequence[str]) -> pl.DataFrame:
    """``v_profiles`` rows of one design (all trials), the given quantity columns and the trial's
    toe-off (``toe_off_pct``, % gait cycle), ordered by subject, trial and gait %."""
    con = open_read_only(db_path)
    try:
        sql = (f"SELECT p.subject_id, p.trial, p.gait_pct, {', '.join('p.' + q for q in quantities)}, "
               "t.toe_off_pct FROM v_profiles p LEFT JOIN trials t ON t.subject_id = p.subject_id "
               "AND t.trial = p.trial AND t.condition = p.condition "
               "WHERE p.source = ? AND p.condition = ? AND p.device = ? AND p.label = ? "
               "ORDER BY p.subject_id, p.trial, p.gait_pct")
        return _frame(con, sql, [source, condition, device, label])
    finally:
        con.close()


#: Joints and directions of the joint-reaction views (docs/store.md, v_joint_reactions).
REACTION_JOINTS = ("hip", "knee", "patellofemoral")
REACTION_DIRECTIONS = ("anterior_posterior", "proximal_distal", "medial_lateral")


def read_reaction_profiles(db_path: Path | str, source: str, condition: str, device: str,
                           label: str) -> pl.DataFrame:
    """``v_joint_reactions`` of one design, wide: one row per trial and gait %, columns
    ``{joint}_{direction}_bw`` (body weights; docs/store.md for frames and signs) and the trial's
    ``toe_off_pct``; ordered by subject, trial and gait %. Empty when the source has no reactions."""
    cols = ", ".join(f"max(r.force_bw) FILTER (WHERE r.joint = '{j}' AND r.direction = '{d}') AS {j}_{d}_bw"
                     for j in REACTION_JOINTS for d in REACTION_DIRECTIONS)
    con = open_read_only(db_path)
    try:
        sql = (f"SELECT r.subject_id, r.trial, r.gait_pct, {cols}, any_value(t.toe_off_pct) AS toe_off_pct "
               "FROM v_joint_reactions r LEFT JOIN trials t ON t.subject_id = r.subject_id "
               "AND t.trial = r.trial AND t.condition = r.condition "
               "WHERE r.source = ? AND r.condition = ? AND r.device = ? AND r.label = ? "
               "GROUP BY r.subject_id, r.trial, r.gait_pct ORDER BY r.subject_id, r.trial, r.gait_pct")
        return _frame(con, sql, [source, condition, device, label])
    finally:
        con.close()


def read_reaction_peaks(db_path: Path | str, source: str, condition: str, device: str,
                        label: str) -> pl.DataFrame:
    """``v_joint_reaction_peaks`` of one design: subject_id, trial, joint, direction, phase,
    peak_bw, change_pct_vs_unassisted, peak_gait_pct (docs/store.md)."""
    con = open_read_only(db_path)
    try:
        sql = ("SELECT subject_id, trial, joint, direction, phase, peak_bw, change_pct_vs_unassisted, "
               "peak_gait_pct FROM v_joint_reaction_peaks "
               "WHERE source = ? AND condition = ? AND device = ? AND label = ? "
               "ORDER BY subject_id, trial, joint, direction, phase")
        return _frame(con, sql, [source, condition, device, label])
    finally:
        con.close()
