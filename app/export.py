"""CSV export of the configuration table (key ``e``), testable without a UI.

The file is the table as shown (sorted as on screen), preceded by ``#`` lines: what was exported
(store, source, condition, sort, designs, time) and every setting with its value (units in the
names; ``regen_efficiency`` as a fraction; ``auto`` for an automatic transmission ratio).
Column names and units: docs/calculator.md ("Result columns").
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import io
from pathlib import Path

import polars as pl


def export_path(export_dir: Path, source: str, condition: str) -> Path:
    """``<export_dir>/exopareto_<source>_<condition>.csv`` (overwritten by each export)."""
    return Path(export_dir) / f"exopareto_{source}_{condition}.csv"


def export_meta(db_path: Path | str, source: str, condition: str, sort_key: str | None,
                descending: bool, design_a: tuple[str, str] | None,
                design_b: tuple[str, str] | None, now: _dt.datetime | None = None) -> dict[str, str]:
    """The ``#`` header lines (key → text) describing one export."""
    now = now or _dt.datetime.now(_dt.timezone.utc)
    return {"store": str(db_path), "source": source, "condition": condition,
            "sorted_by": (sort_key or "calculator order") + (" (descending)" if sort_key and descending else ""),
            "design_a": ":".join(design_a or ("-",)), "design_b": ":".join(design_b or ("-",)),
            "exported_at": now.isoformat(timespec="seconds")}


def export_csv(path: Path, frame: pl.DataFrame, settings, meta: dict[str, str]) -> Path:
    """Write ``frame`` as CSV to ``path`` preceded by ``#`` lines with ``meta`` and every setting."""
    lines = ["# exopareto configuration table export"]
    lines += [f"# {k}: {v}" for k, v in meta.items()]
    lines.append("# settings (calculator.settings.Settings; units in the names, "
                 "regen_efficiency as a fraction):")
    for f in dataclasses.fields(settings):
        value = getattr(settings, f.name)
        lines.append(f"#   {f.name} = {'auto' if value is None else value}")
    buf = io.StringIO()
    frame.write_csv(buf)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n" + buf.getvalue(), encoding="utf-8")
    return path


def export_table(export_dir: Path, frame: pl.DataFrame, settings, db_path: Path | str, source: str,
                 sort_key: str | None, descending: bool, design_a: tuple[str, str] | None,
                 design_b: tuple[str, str] | None) -> Path:
    """Write the shown table to :func:`export_path` with its :func:`export_meta` header."""
    path = export_path(export_dir, source, settings.condition)
    meta = export_meta(db_path, source, settings.condition, sort_key, descending, design_a, design_b)
    return export_csv(path, frame, settings, meta)
