"""Writing a store atomically: a fresh temporary file renamed into place, other sources carried.

:func:`atomic_store` works on a temporary copy of the store and renames it into place only when
the whole update succeeded, so an interrupted or failed run leaves the previous store untouched,
and rows of other sources (e.g. an imported reference grid) are carried over.

While an update runs, a marker file ``<db>.building`` (holding the writer's PID) exists beside
the store; readers such as the app use :func:`is_being_rebuilt` to say so.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
from pathlib import Path
from typing import Iterator, Mapping

import duckdb
import polars as pl

from .schema import SCHEMA_VERSION, init_schema, read_schema_version

SIM_TABLES = ("profiles", "muscle_activations", "reaction_profiles", "reaction_peaks")


def building_marker(db_path: Path | str) -> Path:
    p = Path(db_path)
    return p.with_name(p.name + ".building")


def is_being_rebuilt(db_path: Path | str) -> bool:
    """True while another process is writing an update of this store."""
    marker = building_marker(db_path)
    if not marker.exists():
        return False
    try:
        pid = int(marker.read_text().strip() or "0")
    except (OSError, ValueError):
        return True
    if pid <= 0:
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False  # stale marker of a dead writer
    except PermissionError:
        return True
    return True


#: Tables whose rows belong to a source, and how to select the rows of other sources.
_SOURCE_FILTERS = {
    "simulations": "source <> $src",
    "profiles": "sim_id IN (SELECT sim_id FROM prev.simulations WHERE source <> $src)",
    "muscle_activations": "sim_id IN (SELECT sim_id FROM prev.simulations WHERE source <> $src)",
    "reaction_profiles": "sim_id IN (SELECT sim_id FROM prev.simulations WHERE source <> $src)",
    "reaction_peaks": "sim_id IN (SELECT sim_id FROM prev.simulations WHERE source <> $src)",
    "muscles": "source <> $src",
    "provenance": "source <> $src",
}
_SHARED_TABLES = ("subjects", "trials", "configurations")


def _copy_previous(con: duckdb.DuckDBPyConnection, previous: Path, skip_source: str | None) -> None:
    """Copy the rows of a previous store into a fresh one, leaving out ``skip_source``'s rows."""
    con.execute(f"ATTACH '{previous}' AS prev (READ_ONLY)").fetchall()
    try:
        for table in _SHARED_TABLES:
            con.execute(f"INSERT INTO {table} BY NAME SELECT * FROM prev.{table}").fetchall()
        for table, where in _SOURCE_FILTERS.items():
            cond = where.replace("$src", "?") if skip_source is not None else "TRUE"
            params = [skip_source] if skip_source is not None else []
            con.execute(f"INSERT INTO {table} BY NAME SELECT * FROM prev.{table} WHERE {cond}", params).fetchall()
    finally:
        con.execute("DETACH prev").fetchall()


@contextlib.contextmanager
def atomic_store(db_path: Path | str, replacing_source: str | None = None, *,
                 memory_limit: str | None = None,
                 threads: int | None = None) -> Iterator[duckdb.DuckDBPyConnection]:
    """Open a fresh temporary store for writing; rename it into place on success.

    If the store exists with the current schema version, its rows are copied into the new file
    first — all of them, or all but those of ``replacing_source`` (the source about to be
    rewritten, so the new file carries no dead rows). A store of another schema version is not
    copied (the old file is replaced only on success). On any exception the temporary file is
    removed and the existing store is left exactly as it was.

    ``memory_limit`` (DuckDB's setting, e.g. ``'512MB'``) and ``threads`` bound the writer's own
    buffer pool and threads: a streaming writer (:func:`append_simulations` chunk after chunk)
    then keeps a bounded footprint however many rows it writes (DuckDB spills and checkpoints to
    the temporary file).
    """
    final = Path(db_path)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f".{final.name}.tmp-{os.getpid()}")
    marker = building_marker(final)
    for leftover in (tmp, tmp.with_name(tmp.name + ".wal")):
        if leftover.exists():
            leftover.unlink()
    marker.write_text(str(os.getpid()))
    try:
        version = None
        if final.exists():
            try:
                version = read_schema_version(final)
            except duckdb.Error:
                version = None
        config = {}
        if memory_limit is not None:
            config["memory_limit"] = str(memory_limit)
        if threads is not None:
            config["threads"] = int(threads)
        con = duckdb.connect(str(tmp), config=config)
        try:
            init_schema(con)
            if version == SCHEMA_VERSION:
                _copy_previous(con, final.resolve(), replacing_source)
            yield con
            con.execute("CHECKPOINT").fetchall()
        finally:
            con.close()
        os.replace(tmp, final)
    except BaseException:
        for leftover in (tmp, tmp.with_name(tmp.name + ".wal")):
            if leftover.exists():
                leftover.unlink()
        raise
    finally:
        if marker.exists():
            marker.unlink()


def _insert(con: duckdb.DuckDBPyConnection, table: str, df: pl.DataFrame | None) -> None:
    if df is None or df.height == 0:
        return
    con.register("_exo_insert_df", df)
    try:
        con.execute(f"INSERT INTO {table} BY NAME SELECT * FROM _exo_insert_df").fetchall()
    finally:
        con.unregister("_exo_insert_df")


def upsert_trials(con: duckdb.DuckDBPyConnection, trials: pl.DataFrame) -> None:
    """Insert or replace rows of ``trials`` (and ``subjects``) keyed by subject/trial/condition."""
    cols = ["subject_id", "trial", "condition", "body_mass_kg", "cycle_duration_s",
            "toe_off_pct", "toe_off_estimated", "primary_leg"]
    df = trials.select([c for c in cols if c in trials.columns])
    con.register("_exo_trials", df)
    try:
        con.execute("DELETE FROM trials USING _exo_trials n WHERE trials.subject_id = n.subject_id "
                    "AND trials.trial = n.trial AND trials.condition = n.condition").fetchall()
        con.execute("INSERT INTO trials BY NAME SELECT * FROM _exo_trials").fetchall()
        con.execute("INSERT OR REPLACE INTO subjects SELECT subject_id, any_value(body_mass_kg) "
                    "FROM _exo_trials GROUP BY subject_id").fetchall()
    finally:
        con.unregister("_exo_trials")


def upsert_configurations(con: duckdb.DuckDBPyConnection, configs: pl.DataFrame) -> None:
    df = configs.select(["device", "label", "hip_limit_nm", "knee_limit_nm"]).unique(["device", "label"])
    con.register("_exo_cfg", df)
    try:
        con.execute("INSERT OR REPLACE INTO configurations BY NAME SELECT * FROM _exo_cfg").fetchall()
    finally:
        con.unregister("_exo_cfg")


def begin_source(con: duckdb.DuckDBPyConnection, source: str) -> int:
    """Remove every row of ``source`` and return the first free ``sim_id`` for its new rows.

    Then write the source's simulations with :func:`append_simulations` (in one call or in chunks,
    in any order) and close with :func:`finish_source`.
    """
    old_ids = "SELECT sim_id FROM simulations WHERE source = ?"
    for table in SIM_TABLES:
        con.execute(f"DELETE FROM {table} WHERE sim_id IN ({old_ids})", [source]).fetchall()
    con.execute("DELETE FROM simulations WHERE source = ?", [source]).fetchall()
    con.execute("DELETE FROM muscles WHERE source = ?", [source]).fetchall()
    con.execute("DELETE FROM provenance WHERE source = ?", [source]).fetchall()
    return int(con.execute("SELECT coalesce(max(sim_id), 0) + 1 FROM simulations").fetchall()[0][0])


def append_simulations(
    con: duckdb.DuckDBPyConnection,
    source: str,
    first_sim_id: int,
    simulations: pl.DataFrame,
    profiles: pl.DataFrame | None = None,
    muscle_activations: pl.DataFrame | None = None,
    reaction_profiles: pl.DataFrame | None = None,
    reaction_peaks: pl.DataFrame | None = None,
) -> int:
    """Append a chunk of ``source``'s simulations (and their profiles, muscle activations and
    joint reactions).

    ``sim_key`` (integer) numbers the source's simulations 0, 1, … across all its chunks; the
    stored ``sim_id`` is ``first_sim_id + sim_key`` (``first_sim_id`` from :func:`begin_source`),
    so ids do not depend on the order in which chunks are written. ``simulations`` has the
    columns of table ``simulations`` except ``sim_id`` and ``source``, plus ``sim_key``;
    ``profiles``, ``muscle_activations``, ``reaction_profiles`` and ``reaction_peaks`` refer to
    simulations by the same ``sim_key``.
    Configurations met are upserted into ``configurations``. Returns the chunk's simulation count.
    """
    sims = simulations.with_columns(
        (pl.col("sim_key").cast(pl.Int64) + int(first_sim_id)).alias("sim_id"), pl.lit(source).alias("source")
    ).drop("sim_key")
    _insert(con, "simulations", sims)
    upsert_configurations(con, simulations)
    for table, df in (("profiles", profiles), ("muscle_activations", muscle_activations),
                      ("reaction_profiles", reaction_profiles), ("reaction_peaks", reaction_peaks)):
        if df is not None and df.height:
            df = df.with_columns((pl.col("sim_key").cast(pl.Int64) + int(first_sim_id)).alias("sim_id")).drop("sim_key")
            _insert(con, table, df)
    return sims.height


def finish_source(
    con: duckdb.DuckDBPyConnection,
    source: str,
    muscles: pl.DataFrame | None = None,
    provenance: Mapping[str, object] | None = None,
) -> int:
    """Write ``source``'s muscle parameters and provenance (``created_at`` added if absent).
    Returns the number of simulations of the source now in the store."""
    if muscles is not None and muscles.height:
        _insert(con, "muscles", muscles.with_columns(pl.lit(source).alias("source")))
    prov = dict(provenance or {})
    prov.setdefault("created_at", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"))
    rows = [(source, k, v if isinstance(v, str) else json.dumps(v, default=str)) for k, v in prov.items()]
    con.executemany("INSERT INTO provenance VALUES (?, ?, ?)", rows)
    return int(con.execute("SELECT count(*) FROM simulations WHERE source = ?", [source]).fetchall()[0][0])


def replace_source(
    con: duckdb.DuckDBPyConnection,
    source: str,
    simulations: pl.DataFrame,
    profiles: pl.DataFrame | None = None,
    muscle_activations: pl.DataFrame | None = None,
    muscles: pl.DataFrame | None = None,
    provenance: Mapping[str, object] | None = None,
    reaction_profiles: pl.DataFrame | None = None,
    reaction_peaks: pl.DataFrame | None = None,
) -> int:
    """Replace every row of ``source`` with the given frames. Returns the number of simulations.

    ``simulations`` has the columns of table ``simulations`` except ``sim_id`` and ``source``,
    plus an integer ``sim_key`` unique within the frame; ``profiles``, ``muscle_activations``,
    ``reaction_profiles`` and ``reaction_peaks`` refer to simulations by the same ``sim_key``.
    Ids are assigned here. (One chunk of :func:`begin_source` / :func:`append_simulations` /
    :func:`finish_source`.)
    """
    first = begin_source(con, source)
    n = append_simulations(con, source, first, simulations, profiles, muscle_activations,
                           reaction_profiles=reaction_profiles, reaction_peaks=reaction_peaks)
    finish_source(con, source, muscles, provenance)
    return n
