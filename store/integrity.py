"""What is at a store path, whether it may be replaced, and the content checksum of each source.

:func:`inspect_store` classifies a path without modifying it (missing, directory, empty, not a
DuckDB file, damaged, locked by another program, a foreign DuckDB database, another schema
version, a readable exopareto store) and lists what a replacement would destroy.
:func:`check_writable` is the rule every writer applies before writing (docs/store.md):
never replace what cannot be read, unless ``force`` is given, and never a directory or a file
another program holds open.

Checksums: at write time each source gets a provenance row ``content_checksum`` (JSON) with,
per table holding its rows (:func:`_source_tables`), the row count and the exact sum of DuckDB's 64-bit ``hash()`` of every row of that
source (order-independent; a changed, lost or added row changes it). :func:`verify_checksums`
recomputes them (``solver db info --check`` through :func:`exopareto.store.read.verify_checksums`,
the app at start, every writer for the sources it carries over). DuckDB's ``hash()`` is not guaranteed stable across DuckDB versions, so the
version is recorded and a checksum written by another DuckDB version is reported as
*unverifiable* (rewrite the store to re-record it), never as a mismatch.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import stat
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import duckdb

from .lock import name_problem, real_path
from .schema import SCHEMA_VERSION, StoreError, init_schema
from .sql import ident, literal, single_create

CHECKSUM_KEY = "content_checksum"
CHECKSUM_ALGORITHM = "duckdb-hash-sum-v1"

#: kinds a writer may replace without --force (nothing in them can be lost)
_HARMLESS = {"missing", "empty", "blank"}
#: kinds --force may replace (their content is destroyed, and said so)
_FORCEABLE = {"unreadable", "not_duckdb", "damaged", "foreign", "other_schema", "bad_schema_version"}

_DUCKDB_MAGIC = b"DUCK"   # bytes 8–11 of every DuckDB database file

def _file_type(mode: int) -> str:
    for test, what in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


@lru_cache(maxsize=1)
def exopareto_objects() -> tuple[frozenset[str], frozenset[str]]:
    """Names of the tables and views the exopareto schema defines (from the shipped DDL)."""
    con = duckdb.connect(":memory:")
    try:
        init_schema(con)
        tables = frozenset(r[0] for r in con.execute(
            "SELECT table_name FROM duckdb_tables() WHERE schema_name = 'main'").fetchall())
        views = frozenset(r[0] for r in con.execute(
            "SELECT view_name FROM duckdb_views() WHERE NOT internal AND schema_name = 'main'").fetchall())
    finally:
        con.close()
    return tables, views


@dataclass(frozen=True)
class StoreStatus:
    """What is at a store path (see :func:`inspect_store`)."""

    path: str
    #: 'missing' | 'directory' | 'not_regular' (device, FIFO, socket) | 'bad_name' (too long) | 'empty' | 'unreadable' | 'not_duckdb' | 'damaged' | 'locked' |
    #: 'blank' (a DuckDB file with nothing in it) | 'foreign' (DuckDB without the exopareto
    #: schema) | 'bad_schema_version' | 'other_schema' | 'ok'
    kind: str
    detail: str = ""
    size_bytes: int = 0
    schema_version: str | None = None
    #: simulations per source (exopareto stores)
    simulations: dict = field(default_factory=dict)
    #: user tables (name → rows) and views beside the exopareto schema, copied on rewrite
    user_tables: dict = field(default_factory=dict)
    user_views: tuple = ()
    #: user objects a rewrite cannot carry (sequences, macros, types, other schemas)
    uncopyable: tuple = ()
    #: PID of the process holding a DuckDB lock on the file (kind 'locked')
    locked_by_pid: int | None = None
    #: hard links of the file (names of the same inode); writers refuse more than one
    links: int = 1

    @property
    def readable(self) -> bool:
        return self.kind == "ok"

    def contents(self) -> str:
        """What the file holds, in a few words (for messages and for --force)."""
        k = self.kind
        size = f"{self.size_bytes:,} bytes"
        if k == "missing":
            return "nothing (no file)"
        if k == "empty":
            return "an empty file (0 bytes)"
        if k == "blank":
            return f"an empty DuckDB database ({size})"
        if k == "directory":
            return "a directory"
        if k == "not_regular":
            return self.detail
        if k in ("unreadable", "not_duckdb", "damaged"):
            return f"a file of {size} that cannot be read as a store ({self.detail})"
        if k == "locked":
            return f"a DuckDB file ({size}) open in another program"
        parts = []
        if self.simulations:
            parts.append(", ".join(f"{n:,} simulations of source '{s}'" for s, n in self.simulations.items()))
        if self.user_tables:
            parts.append("tables " + ", ".join(f"{t} ({n:,} rows)" for t, n in self.user_tables.items()))
        if self.user_views:
            parts.append("views " + ", ".join(self.user_views))
        if self.uncopyable:
            parts.append(", ".join(self.uncopyable))
        what = "; ".join(parts) or "no rows"
        if k == "foreign":
            return f"a DuckDB database without the exopareto schema ({size}): {what}"
        if k in ("other_schema", "bad_schema_version"):
            return f"an exopareto store of schema version {self.schema_version!r} ({size}): {what}"
        return f"an exopareto store ({size}): {what}"

    def problem(self) -> str | None:
        """One sentence saying why this is not a readable store of this schema, or None."""
        p, k = self.path, self.kind
        if k == "ok":
            return None
        if k == "missing":
            return f"store {p} does not exist"
        if k == "directory":
            return f"store {p} is a directory, not a DuckDB file"
        if k == "not_regular":
            return f"store {p} is {self.detail}, not a regular file"
        if k == "bad_name":
            return f"store {p} cannot be used: {self.detail}"
        if k == "empty":
            return f"store {p} is an empty file (0 bytes)"
        if k == "unreadable":
            return f"store {p} cannot be read: {self.detail}"
        if k == "not_duckdb":
            return f"store {p} is not a DuckDB database file ({self.detail})"
        if k == "damaged":
            return f"store {p} is damaged: {self.detail}"
        if k == "locked":
            who = f"PID {self.locked_by_pid}" if self.locked_by_pid else "another program"
            return (f"store {p} is in use by another program ({who} holds DuckDB's lock on it); "
                    "close it there first")
        if k == "blank":
            return f"store {p} is an empty DuckDB database (no exopareto schema)"
        if k == "foreign":
            return f"store {p} is not an exopareto store (a DuckDB database without the exopareto schema)"
        if k == "bad_schema_version":
            return f"store {p} has a schema_version that is not an integer: {self.schema_version!r}"
        if k == "other_schema":
            return (f"store {p} has schema version {self.schema_version}, this exopareto reads "
                    f"version {SCHEMA_VERSION}")
        return f"store {p}: {self.detail or k}"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def inspect_store(db_path: Path | str, *, deep: bool = False) -> StoreStatus:
    """Classify what is at ``db_path`` without changing anything (read-only, never raises).

    ``deep`` also lists the user objects a rewrite cannot carry (sequences, macros, types, other
    schemas; ``uncopyable``) — a slower catalog scan (~0.1 s), done by writers only.
    """
    p = Path(db_path)
    sp = str(p)
    try:
        # the type first, from the inode (stat never opens, so a FIFO cannot block us)
        info = os.stat(p)
    except FileNotFoundError:
        return StoreStatus(sp, "missing")
    except OSError as exc:
        import errno

        if exc.errno == errno.ENAMETOOLONG:   # no such file can exist: say why, not "cannot be read"
            return StoreStatus(sp, "bad_name", name_problem(p) or "its file name is longer than this file "
                               "system allows")
        return StoreStatus(sp, "unreadable", exc.strerror or _first_line(exc))
    if stat.S_ISDIR(info.st_mode):
        return StoreStatus(sp, "directory")
    if not stat.S_ISREG(info.st_mode):
        return StoreStatus(sp, "not_regular", _file_type(info.st_mode))
    if (bad := name_problem(p)) is not None:
        return StoreStatus(sp, "bad_name", bad, info.st_size, links=info.st_nlink)
    size = info.st_size
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):   # swapped since the stat above
                return StoreStatus(sp, "not_regular", _file_type(os.fstat(fd).st_mode))
            head = os.read(fd, 16)
        finally:
            os.close(fd)
    except OSError as exc:
        return StoreStatus(sp, "unreadable", exc.strerror or _first_line(exc), size, links=info.st_nlink)
    if size == 0:
        return StoreStatus(sp, "empty", links=info.st_nlink)
    if len(head) < 12 or head[8:12] != _DUCKDB_MAGIC:
        return StoreStatus(sp, "not_duckdb", f"{size:,} bytes without the DuckDB file header", size,
                           links=info.st_nlink)
    try:
        con = duckdb.connect(sp, read_only=True)
    except duckdb.Error as exc:
        msg = _first_line(exc)
        if "Could not set lock" in msg or "Conflicting lock" in msg:
            m = re.search(r"PID (\d+)", msg)
            return StoreStatus(sp, "locked", msg, size, locked_by_pid=int(m.group(1)) if m else None)
        return StoreStatus(sp, "damaged", f"DuckDB cannot open it: {msg}", size)
    except OSError as exc:  # pragma: no cover - DuckDB reports I/O as duckdb.Error
        return StoreStatus(sp, "unreadable", exc.strerror or _first_line(exc), size)
    try:
        return replace(_classify(con, sp, size, deep), links=info.st_nlink)
    except duckdb.Error as exc:
        return StoreStatus(sp, "damaged", f"DuckDB cannot read it: {_first_line(exc)}", size)
    finally:
        con.close()


def _classify(con: duckdb.DuckDBPyConnection, sp: str, size: int, deep: bool) -> StoreStatus:
    exo_tables, exo_views = exopareto_objects()
    tables = [r[0] for r in con.execute(
        "SELECT table_name FROM duckdb_tables() WHERE schema_name = 'main' ORDER BY table_oid").fetchall()]
    views = [r[0] for r in con.execute(
        "SELECT view_name FROM duckdb_views() WHERE NOT internal AND NOT temporary AND schema_name = 'main' "
        "ORDER BY view_oid").fetchall()]
    other = []
    if deep:
        other += [f"table {s}.{t}" for s, t in con.execute(
            "SELECT schema_name, table_name FROM duckdb_tables() WHERE schema_name <> 'main'").fetchall()]
        other += [f"sequence {n}" for (n,) in con.execute(
            "SELECT sequence_name FROM duckdb_sequences() WHERE NOT temporary").fetchall()]
        other += [f"macro {n}" for (n,) in con.execute(
            "SELECT DISTINCT function_name FROM duckdb_functions() WHERE NOT internal").fetchall()]
        other += [f"type {n}" for (n,) in con.execute(
            "SELECT type_name FROM duckdb_types() WHERE NOT internal").fetchall()]
    user_tables = {t: con.execute(f"SELECT count(*) FROM main.{ident(t)}").fetchall()[0][0]
                   for t in tables if t not in exo_tables}
    user_views = tuple(v for v in views if v not in exo_views)
    common = dict(size_bytes=size, user_tables=user_tables, user_views=user_views, uncopyable=tuple(other))
    if not tables and not views and not other:
        return StoreStatus(sp, "blank", **common)
    if "schema_info" not in tables:
        return StoreStatus(sp, "foreign", **common)
    rows = con.execute("SELECT value FROM schema_info WHERE key = 'schema_version'").fetchall()
    raw = rows[0][0] if rows else None
    sims = {}
    if "simulations" in tables:
        try:
            sims = dict(con.execute("SELECT source, count(*) FROM simulations GROUP BY 1 ORDER BY 1").fetchall())
        except duckdb.Error:
            sims = {}
    common["simulations"] = sims
    try:
        version = int(str(raw).strip())
    except (TypeError, ValueError):
        return StoreStatus(sp, "bad_schema_version", schema_version=raw, **common)
    if version != SCHEMA_VERSION:
        return StoreStatus(sp, "other_schema", schema_version=str(version), **common)
    return StoreStatus(sp, "ok", schema_version=str(version), **common)


def unverified_refusal(db_path, res: dict) -> str:
    """The refusal of a writer asked to carry a source it cannot verify (``res`` of verify_*)."""
    what = {"mismatch": "refusing to carry altered rows into a new store",
            "damaged": "refusing to carry damaged rows into a new store",
            "missing": "refusing to carry (and re-sign) rows nobody can verify",
            "unverifiable": "refusing to carry (and re-sign) rows that cannot be verified here"}.get(res["status"], "refusing")
    return (f"store {db_path}: {_label(res['source'])} {res['status'].upper()}: {res['detail']}; {what} "
            "(nothing was written). Rewrite that source (`solver build-db` for 'exopareto', "
            "`solver import-reference` for 'reference'), or add --force to carry it as it is (it is not "
            "re-signed: it keeps failing `solver db info --check`).")


def check_writable(db_path: Path | str, *, force: bool = False, verify: bool = False,
                   skip_source: str | None = None) -> StoreStatus:
    """Apply the writers' rule to ``db_path``; return its status or raise :class:`StoreError`.

    A missing path, an empty file and an empty DuckDB database may be written. A readable store
    of this schema is rewritten with its other sources and its user tables and views carried
    over (user sequences, macros or types cannot be carried: refused without ``force``).
    Anything else that exists — unreadable, not DuckDB, damaged, a foreign database, another
    schema version — is refused unless ``force``; a directory or a file another program holds
    open is always refused. The message says what ``--force`` would destroy. With ``verify``, a
    readable store's content checksums are verified too (a damaged source is refused unless
    ``force``), as the writer will do when it carries the sources over — but before any work.
    """
    from .lock import describe_holder, holds_lock, is_being_rebuilt

    st = inspect_store(db_path, deep=True)
    if not holds_lock(db_path) and is_being_rebuilt(db_path):
        from .lock import StoreBusyError

        raise StoreBusyError(f"store {db_path} is being written by another process "
                             f"({describe_holder(db_path)}); wait for it to finish and run this again")
    if st.kind == "missing" and (bad := name_problem(db_path)) is not None:
        raise StoreError(f"store {db_path}: {bad} (nothing was written)")
    if st.links > 1 and st.kind != "missing":
        raise StoreError(f"store {db_path} has {st.links} hard links (names of the same file); a writer "
                         "replaces the file under one name only and would leave the others holding the "
                         f"old version: refusing (nothing was written). Remove the other links "
                         f"(`find / -samefile {db_path}`) or give another --db")
    if st.kind in ("not_regular", "bad_name"):
        raise StoreError(f"{st.problem()}; refusing to write it, even with --force (nothing was written)")
    if st.kind not in ("missing", "directory", "locked", "unreadable") and not force and _write_protected(db_path):
        raise StoreError(f"store {db_path} is write-protected (mode {stat.S_IMODE(os.stat(db_path).st_mode):04o}); "
                         "refusing to replace it (nothing was written). Make it writable (chmod u+w) or add "
                         "--force to replace it anyway")
    if st.kind in _HARMLESS:
        return st
    if st.kind == "directory":
        raise StoreError(f"{st.problem()}; give --db a file name (e.g. {Path(db_path) / 'exopareto.duckdb'})")
    if st.kind == "locked":
        raise StoreError(f"{st.problem()}; nothing was written")
    if st.kind == "ok":
        if st.uncopyable and not force:
            raise StoreError(f"store {db_path} holds objects a rewrite cannot carry over "
                             f"({', '.join(st.uncopyable)}); refusing to replace it (nothing was "
                             "written). Add --force to rewrite it without them.")
        if verify and not force:
            con = duckdb.connect(str(db_path), read_only=True)
            try:
                sources = [r[0] for r in con.execute(
                    "SELECT source FROM simulations UNION SELECT source FROM provenance").fetchall()]
                for res in [verify_source(con, src) for src in sources] + [verify_shared(con)]:
                    if res["status"] != "ok" and res["source"] != skip_source:
                        raise StoreError(unverified_refusal(db_path, res))
            except duckdb.Error as exc:
                raise StoreError(f"store {db_path} is damaged: DuckDB cannot read all of it "
                                 f"({_first_line(exc)}); refusing to replace it (nothing was written); "
                                 "--force replaces it and destroys it") from None
            finally:
                con.close()
        return st
    if st.kind in _FORCEABLE:
        if force:
            return st
        raise StoreError(f"{st.problem()}; refusing to replace it (nothing was written). "
                         f"Use another --db, or add --force to replace it and destroy "
                         f"{st.contents()}.")
    raise StoreError(st.problem() or f"store {db_path}: cannot be written")  # pragma: no cover


def _write_protected(db_path: Path | str) -> bool:
    """True for a file nobody may write (no w bit, as a 0444 file; root included) or this user may not."""
    try:
        return (os.stat(db_path).st_mode & 0o222) == 0 or not os.access(db_path, os.W_OK)
    except OSError:
        return False


def _label(name: str) -> str:
    return name if name == SHARED else f"source '{name}'"


def force_destroys(st: StoreStatus) -> str | None:
    """What writing with --force over ``st`` destroys (a phrase), or None when nothing is lost."""
    if st.kind in _HARMLESS or st.kind in ("directory", "locked", "not_regular", "bad_name"):
        return None
    if st.kind == "ok":
        return ", ".join(st.uncopyable) if st.uncopyable else None
    return st.contents()


# --------------------------------------------------------------------------------------------
# user objects carried over a rewrite


def copy_user_objects(con: duckdb.DuckDBPyConnection, prev_alias: str, *, force: bool = False) -> list[str]:
    """Recreate the previous store's user tables (with their rows), indexes and views in ``con``.

    ``prev_alias`` is the attached previous store. Returns the names copied. Names are quoted
    (:func:`.sql.ident`); a definition read from the store is executed only when DuckDB's parser
    finds it to be exactly one CREATE statement of that object (:func:`.sql.single_create`);
    anything else is refused (:class:`StoreError`), or with ``force`` left out.
    """
    exo_tables, exo_views = exopareto_objects()
    copied, skipped = [], []
    db = literal(prev_alias)
    prev_q = ident(prev_alias)

    def checked(kind: str, name: str, sql) -> str | None:
        text = single_create(con, sql, kind, name)
        if text is None:
            if not force:
                raise StoreError(f"the store's {kind.lower()} {name!r} has a definition that is not one plain "
                                 f"CREATE {kind} statement ({str(sql)[:80]!r}); refusing to execute it "
                                 "(nothing was written); add --force to rewrite the store without it")
            skipped.append(name)
        return text

    rows = con.execute(
        f"SELECT table_name, sql FROM duckdb_tables() WHERE database_name = {db} "
        "AND schema_name = 'main' ORDER BY table_oid").fetchall()
    for name, sql in rows:
        if name in exo_tables:
            continue
        text = checked("TABLE", name, sql)
        if text is None:
            continue
        con.execute(text).fetchall()
        con.execute(f"INSERT INTO main.{ident(name)} SELECT * FROM {prev_q}.main.{ident(name)}").fetchall()
        copied.append(name)
    for name, sql in con.execute(
            f"SELECT index_name, sql FROM duckdb_indexes() WHERE database_name = {db} "
            "AND schema_name = 'main' AND sql IS NOT NULL").fetchall():
        text = checked("INDEX", name, sql) if sql else None
        if text is not None:
            con.execute(text).fetchall()
    for name, sql in con.execute(
            f"SELECT view_name, sql FROM duckdb_views() WHERE database_name = {db} "
            "AND schema_name = 'main' AND NOT internal ORDER BY view_oid").fetchall():
        if name in exo_views:
            continue
        text = checked("VIEW", name, sql)
        if text is None:
            continue
        con.execute(text).fetchall()
        copied.append(name)
    return copied


# --------------------------------------------------------------------------------------------
# content checksums


def _source_tables(con: duckdb.DuckDBPyConnection) -> dict[str, str]:
    """The checksum query of every table holding a source's rows: ``simulations``, ``muscles``,
    ``provenance`` (without the checksum row itself) and every exopareto table keyed by ``sim_id``
    (profiles, muscle activations, joint reactions, …: found in the schema, so a table added in a
    later schema version is covered without a change here)."""
    exo_tables = exopareto_objects()[0]
    keyed = sorted(t for (t,) in con.execute(
        "SELECT DISTINCT table_name FROM information_schema.columns WHERE column_name = 'sim_id' "
        "AND table_schema = 'main' AND table_name <> 'simulations'").fetchall() if t in exo_tables)
    agg = "SELECT count(*), coalesce(sum(hash(t)::HUGEINT), 0)"
    ids = "sim_id IN (SELECT sim_id FROM simulations WHERE source = $src)"
    out = {"simulations": f"{agg} FROM simulations t WHERE source = $src"}
    out.update({table: f"{agg} FROM main.{ident(table)} t WHERE {ids}" for table in keyed})
    out["muscles"] = f"{agg} FROM muscles t WHERE source = $src"
    out["provenance"] = f"{agg} FROM provenance t WHERE source = $src AND key <> {literal(CHECKSUM_KEY)}"
    return out


def compute_checksum(con: duckdb.DuckDBPyConnection, source: str) -> dict:
    """The content checksum of one source: per table [rows, sum of row hashes as text]."""
    out = {}
    for table, sql in _source_tables(con).items():
        n, h = con.execute(sql, {"src": source}).fetchall()[0]
        out[table] = [int(n), str(h)]
    return out


def record_checksum(con: duckdb.DuckDBPyConnection, source: str) -> dict:
    """Compute the checksum of ``source`` in ``con`` and store it in its provenance."""
    value = {"algorithm": CHECKSUM_ALGORITHM, "duckdb_version": duckdb.__version__,
             "recorded_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
             "tables": compute_checksum(con, source)}
    con.execute("DELETE FROM provenance WHERE source = ? AND key = ?", [source, CHECKSUM_KEY]).fetchall()
    con.execute("INSERT INTO provenance VALUES (?, ?, ?)", [source, CHECKSUM_KEY, json.dumps(value)]).fetchall()
    return value


#: schema_info key of the checksum of the tables shared by all sources
SHARED_CHECKSUM_KEY = "shared_tables_checksum"
#: the name verify_checksums reports the shared tables under
SHARED = "(shared tables)"
_SHARED_TABLES = ("subjects", "trials", "configurations")


def compute_shared_checksum(con: duckdb.DuckDBPyConnection) -> dict:
    """Checksum of the tables every source shares (subjects, trials, configurations)."""
    out = {}
    for table in _SHARED_TABLES:
        n, h = con.execute(f"SELECT count(*), coalesce(sum(hash(t)::HUGEINT), 0) FROM main.{ident(table)} t").fetchall()[0]
        out[table] = [int(n), str(h)]
    return out


def record_shared_checksum(con: duckdb.DuckDBPyConnection) -> dict:
    """Compute the shared tables' checksum in ``con`` and store it in ``schema_info``."""
    value = {"algorithm": CHECKSUM_ALGORITHM, "duckdb_version": duckdb.__version__,
             "recorded_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
             "tables": compute_shared_checksum(con)}
    con.execute("INSERT OR REPLACE INTO schema_info VALUES (?, ?)", [SHARED_CHECKSUM_KEY, json.dumps(value)]).fetchall()
    return value


def _compare(name: str, rec_text: str | None, compute) -> dict:
    if rec_text is None:
        return {"source": name, "status": "missing", "detail": "no content checksum recorded"}
    try:
        rec = json.loads(rec_text)
        tables = rec["tables"]
        algo, ver = rec.get("algorithm"), rec.get("duckdb_version")
    except (TypeError, ValueError, KeyError):
        return {"source": name, "status": "mismatch", "detail": "the recorded checksum is not valid JSON"}
    if algo != CHECKSUM_ALGORITHM or ver != duckdb.__version__:
        return {"source": name, "status": "unverifiable",
                "detail": f"recorded with {algo} on DuckDB {ver}; this is DuckDB {duckdb.__version__} "
                          "(rewrite the store to re-record it)"}
    try:
        now = compute()
    except duckdb.Error as exc:
        return {"source": name, "status": "damaged", "detail": f"DuckDB cannot read its rows: {_first_line(exc)}"}
    bad = []
    for table, (n, h) in now.items():
        want = tables.get(table)
        if want is None or int(want[0]) != n or str(want[1]) != h:
            got = "absent" if want is None else f"{int(want[0]):,} rows"
            same_n = want is not None and int(want[0]) == n
            bad.append(f"{table} ({n:,} rows now, {got} recorded{', contents differ' if same_n else ''})")
    if bad:
        return {"source": name, "status": "mismatch", "detail": "content differs from its checksum: " + "; ".join(bad)}
    first = next(iter(now.values()))
    what = "simulations" if "simulations" in now else "rows"
    return {"source": name, "status": "ok", "detail": f"{first[0]:,} {what} verified"}


#: the name verify_checksums reports the schema's own views and tables under
SCHEMA_OBJECTS = "(views and tables)"


@lru_cache(maxsize=1)
def _canonical_definitions() -> dict[tuple[str, str], str]:
    """(kind, name) → the definition DuckDB gives each exopareto view and table built from the
    shipped DDL (the reference a store's own definitions are compared with)."""
    con = duckdb.connect(":memory:")
    try:
        init_schema(con)
        return _definitions(con)
    finally:
        con.close()


def _definitions(con: duckdb.DuckDBPyConnection) -> dict[tuple[str, str], str]:
    out = {("view", n): sql for n, sql in con.execute(
        "SELECT view_name, sql FROM duckdb_views() WHERE NOT internal AND NOT temporary "
        "AND schema_name = 'main' AND database_name = current_database()").fetchall()}
    out.update({("table", n): sql for n, sql in con.execute(
        "SELECT table_name, sql FROM duckdb_tables() WHERE NOT temporary AND schema_name = 'main' "
        "AND database_name = current_database()").fetchall()})
    return out


def verify_schema_objects(con: duckdb.DuckDBPyConnection) -> dict:
    """Compare the store's exopareto views and tables with the shipped DDL (a replaced view such as
    ``CREATE OR REPLACE VIEW v_simulations …`` changes every number read through it).

    status 'ok' | 'mismatch' (names the objects) | 'unverifiable' (the store was written by
    another DuckDB version, whose text of the same definition may differ) | 'damaged'.
    """
    want = _canonical_definitions()
    try:
        have = _definitions(con)
    except duckdb.Error as exc:
        return {"source": SCHEMA_OBJECTS, "status": "damaged", "detail": f"DuckDB cannot list them: {_first_line(exc)}"}
    bad = [f"{kind} {name} {'missing' if have.get((kind, name)) is None else 'differs from the schema'}"
           for (kind, name), sql in sorted(want.items()) if have.get((kind, name)) != sql]
    if not bad:
        return {"source": SCHEMA_OBJECTS, "status": "ok",
                "detail": f"{sum(k == 'view' for k, _ in want)} views and {sum(k == 'table' for k, _ in want)} "
                          "tables as the schema defines them"}
    try:
        rec = con.execute("SELECT value FROM schema_info WHERE key = ?", [SHARED_CHECKSUM_KEY]).fetchall()
        ver = json.loads(rec[0][0]).get("duckdb_version") if rec else None
    except (duckdb.Error, TypeError, ValueError, AttributeError):
        ver = None
    if ver is not None and ver != duckdb.__version__:
        return {"source": SCHEMA_OBJECTS, "status": "unverifiable",
                "detail": f"written on DuckDB {ver}, this is DuckDB {duckdb.__version__}: "
                          f"{'; '.join(bad)} (rewrite the store to check again)"}
    return {"source": SCHEMA_OBJECTS, "status": "mismatch", "detail": "altered: " + "; ".join(bad)}


def verify_shared(con: duckdb.DuckDBPyConnection) -> dict:
    """Verify the shared tables' checksum (see :func:`verify_source`)."""
    try:
        rows = con.execute("SELECT value FROM schema_info WHERE key = ?", [SHARED_CHECKSUM_KEY]).fetchall()
    except duckdb.Error as exc:
        return {"source": SHARED, "status": "damaged", "detail": f"DuckDB cannot read schema_info: {_first_line(exc)}"}
    return _compare(SHARED, rows[0][0] if rows else None, lambda: compute_shared_checksum(con))


def verify_source(con: duckdb.DuckDBPyConnection, source: str) -> dict:
    """Recompute one source's checksum and compare: {'source', 'status', 'detail'}.

    status: 'ok' | 'mismatch' (names the tables) | 'missing' (no checksum recorded: a store
    written before checksums existed) | 'unverifiable' (recorded by another DuckDB version or
    algorithm) | 'damaged' (DuckDB could not read the rows).
    """
    try:
        rows = con.execute("SELECT value FROM provenance WHERE source = ? AND key = ?",
                           [source, CHECKSUM_KEY]).fetchall()
    except duckdb.Error as exc:
        return {"source": source, "status": "damaged", "detail": f"DuckDB cannot read its provenance: {_first_line(exc)}"}
    return _compare(source, rows[0][0] if rows else None, lambda: compute_checksum(con, source))
