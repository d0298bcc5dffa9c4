"""Can the app show this store? One function, :func:`check_store`, testable without a UI.

The app opens :class:`~exopareto.app.widgets.store_error_screen.StoreErrorScreen` with the
:class:`StoreProblem` returned here (missing, a directory, empty, not an exopareto store, another
schema version, being rebuilt, no results, unreadable), with the commands that build the store.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class StoreProblem:
    """Why the store cannot be shown and what to run about it."""

    kind: str            # 'missing' | 'empty' | 'no_schema' | 'old_schema' | 'rebuilding' | 'no_results' | 'unreadable'
    db_path: str
    title: str
    detail: str
    commands: tuple[str, ...]


def build_commands(db_path: Path | str) -> tuple[str, ...]:
    """Commands that (re)build a store at ``db_path``."""
    return (f"solver build-db --db {db_path}", f"solver import-reference --db {db_path}")


def unreadable(db_path: Path | str, exc: BaseException) -> StoreProblem:
    """The problem to show when reading the store failed with ``exc``."""
    return StoreProblem("unreadable", str(db_path), "The store cannot be read",
                        f"{type(exc).__name__}: {exc}", build_commands(db_path))


def check_store(db_path: Path | str) -> StoreProblem | None:
    """What prevents the app from showing ``db_path``, or None when it can be read."""
    import duckdb

    from exopareto import store

    p = Path(db_path)
    cmds = build_commands(p)
    if store.is_being_rebuilt(p):
        marker = store.building_marker(p)
        try:
            pid = marker.read_text().strip()
        except OSError:
            pid = "?"
        return StoreProblem("rebuilding", str(p), "The store is being rebuilt",
                            f"Another process (PID {pid}) is writing a new version of this store "
                            f"(marker {marker.name}). This screen re-checks every few seconds and "
                            "opens the store as soon as the update is complete.", ())
    if not p.exists():
        return StoreProblem("missing", str(p), "No store at this path",
                            "The store file does not exist yet.", cmds)
    if p.is_dir():
        return StoreProblem("unreadable", str(p), "The store path is a directory",
                            "--db must name a DuckDB file, not a folder.", cmds)
    if p.stat().st_size == 0:
        return StoreProblem("empty", str(p), "The store file is empty",
                            "The file has 0 bytes (an interrupted copy or a placeholder).", cmds)
    try:
        version = store.read_schema_version(p)
    except (duckdb.Error, OSError) as exc:
        return StoreProblem("no_schema", str(p), "Not an exopareto store",
                            f"DuckDB cannot open it as a database: {exc}", cmds)
    if version is None:
        return StoreProblem("no_schema", str(p), "Not an exopareto store",
                            "The file is a DuckDB database without the exopareto schema "
                            "(no schema_info table).", cmds)
    if version != store.SCHEMA_VERSION:
        age = "an older" if version < store.SCHEMA_VERSION else "a newer"
        return StoreProblem("old_schema", str(p), "Store of another schema version",
                            f"The store has schema version {version} ({age} exopareto); this "
                            f"app reads version {store.SCHEMA_VERSION}. Rebuild it:", cmds)
    try:
        sources = store.list_sources(p)
    except Exception as exc:  # noqa: BLE001 - any read failure becomes a message, not a traceback
        return StoreProblem("unreadable", str(p), "The store cannot be read", str(exc), cmds)
    if not sources:
        return StoreProblem("no_results", str(p), "The store holds no results yet",
                            "The schema is there but no grid has been written into it.", cmds)
    return None
