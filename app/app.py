"""The exopareto Textual app: composes the widgets and routes their messages to the calculator.

Layout (one screen, :class:`MainScreen`): inputs panel on the left; on the right the table of
configurations, and below it the Pareto plot and the profile comparison (plot + RMSE by phase).
The app owns the only ``Settings``; every accepted input change calls
``calculator.core.evaluate`` once and hands the frame to the table and the Pareto plot. Profiles
are read (and compared) only when design A/B, the condition or the source change, and are cached.

A store that cannot be read (missing, empty, other schema version, being rebuilt, no results)
opens :class:`~app.widgets.store_error_screen.StoreErrorScreen` with the command that builds it.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import io
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable

import polars as pl
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, Static

from exopareto.app.messages import DesignChosen, InputRefused, SettingEdited, SourceChosen
from exopareto.app.widgets.config_table import COLUMNS as TABLE_COLUMNS
from exopareto.app.widgets.config_table import SORTABLE as SORT_KEYS
from exopareto.app.widgets.config_table import ConfigTable
from exopareto.app.widgets.help_screen import HelpScreen
from exopareto.app.widgets.inputs_panel import SELECT_FIELDS, InputsPanel
from exopareto.app.widgets.pareto_plot import ParetoPlot
from exopareto.app.widgets.profile_plot import ProfilePlot
from exopareto.app.widgets.rmse_table import RmseTable
from exopareto.app.widgets.store_error_screen import StoreErrorScreen, StoreProblem

# ---------------------------------------------------------------------------------------------
# store checks


def build_commands(db_path: Path | str) -> tuple[str, ...]:
    """Commands that (re)build a store at ``db_path``."""
    return (f"solver build-db --db {db_path}", f"solver import-reference --db {db_path}")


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
        from exopareto.calculator.core import list_sources

        sources = list_sources(p)
    except Exception as exc:  # noqa: BLE001 - any read failure becomes a message, not a traceback
        return StoreProblem("unreadable", str(p), "The store cannot be read", str(exc), cmds)
    if not sources:
        return StoreProblem("no_results", str(p), "The store holds no results yet",
                            "The schema is there but no grid has been written into it.", cmds)
    return None


# ---------------------------------------------------------------------------------------------
# --set overrides


@dataclass
class ViewOptions:
    """What is shown besides the settings: source, designs, profile quantity and actuator, sort."""

    source: str | None = None
    design_a: tuple[str, str] | None = None
    design_b: tuple[str, str] | None = None
    quantity: str = "torque"     # 'torque' | 'power' | 'muscle'
    joint: str = "hip"           # 'hip' | 'knee'
    pareto: str = "penalised"    # 'penalised' | 'raw' (Pareto plot axes, key p)
    sort: str | None = None      # table column key, optionally ':desc'


VIEW_KEYS = ("source", "design_a", "design_b", "quantity", "joint", "sort", "pareto")


def _parse_design(name: str, text: str) -> tuple[str, str]:
    device, sep, label = text.replace("/", ":").partition(":")
    if not sep or device not in ("mono", "bi") or not label:
        raise ValueError(f"{name}: {text!r} is not DEVICE:LABEL (e.g. bi:Cc, mono:ideal)")
    return device, label


def apply_overrides(settings, overrides: dict[str, str]):
    """Apply ``--set name=value`` pairs: ``Settings`` fields (their own units) and view options.

    Returns ``(settings, ViewOptions)``; raises ``ValueError`` naming the offending name.
    """
    view = ViewOptions()
    changes: dict[str, object] = {}
    fields = {f.name: f for f in dataclasses.fields(settings)}
    for name, text in overrides.items():
        if name in VIEW_KEYS:
            if name in ("design_a", "design_b"):
                setattr(view, name, _parse_design(name, text))
            elif name == "quantity" and text not in QUANTITY_ORDER:
                raise ValueError(f"quantity: {text!r} is not one of {', '.join(QUANTITY_ORDER)}")
            elif name == "joint" and text not in ("hip", "knee"):
                raise ValueError(f"joint: {text!r} is not 'hip' or 'knee'")
            elif name == "pareto" and text not in ("penalised", "raw"):
                raise ValueError(f"pareto: {text!r} is not 'penalised' or 'raw'")
            elif name == "sort" and text.partition(":")[0] not in SORT_KEYS:
                raise ValueError(f"sort: {text!r}: column must be one of {', '.join(SORT_KEYS)} "
                                 "(optionally followed by ':desc')")
            else:
                setattr(view, name, text)
            continue
        if name not in fields:
            raise ValueError(f"--set {name}: unknown name; use a Settings field "
                             f"({', '.join(fields)}) or one of {', '.join(VIEW_KEYS)}")
        current = getattr(settings, name)
        if isinstance(current, str):
            changes[name] = text
        elif text.strip().lower() in ("auto", "none") and name.startswith("transmission_ratio"):
            changes[name] = None
        else:
            try:
                changes[name] = float(text)
            except ValueError:
                raise ValueError(f"--set {name}: {text!r} is not a number") from None
    return settings.replace(**changes), view


# ---------------------------------------------------------------------------------------------
# CSV export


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
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n" + buf.getvalue(), encoding="utf-8")
    return path


def export_path(export_dir: Path, source: str, condition: str) -> Path:
    """``<export_dir>/exopareto_<source>_<condition>.csv`` (overwritten by each export)."""
    return Path(export_dir) / f"exopareto_{source}_{condition}.csv"


# ---------------------------------------------------------------------------------------------
# profile comparison view (numbers from exopareto.calculator.profiles / calculator.phases)

#: Short names of Perry's phases for the plot bands (order of ``calculator.phases.PHASES``).
PHASE_SHORT = {"loading_response": "LR", "mid_stance": "MSt", "terminal_stance": "TSt",
               "pre_swing": "PSw", "initial_swing": "ISw", "mid_swing": "MSw",
               "terminal_swing": "TSw", "whole_cycle": "cycle"}
#: Profile quantity shown for each view quantity: (column suffix, unit, plot label).
QUANTITY_COLUMNS = {"torque": ("torque_nm", "N·m", "actuator torque"),
                    "power": ("power_w", "W", "actuator power"),
                    "muscle": ("muscle_moment_nm", "N·m", "muscle-generated joint moment")}
QUANTITY_ORDER = ("torque", "power", "muscle")


@dataclass
class ProfileView:
    """Everything the profile plot and the RMSE table show for designs A and B."""

    message: str | None = None
    curves: list = field(default_factory=list)
    phases: list = field(default_factory=list)
    title: str = ""
    ylabel: str = ""
    rmse_headers: list[str] = field(default_factory=list)
    rmse_rows: list[list[object]] = field(default_factory=list)


def _mean_curve(frame: pl.DataFrame, column: str) -> tuple[list[float], list[float]]:
    """Trial-mean curve of ``column`` per gait % (``calculator.profiles.mean_profile``)."""
    from exopareto.calculator.profiles import mean_profile

    pct, mean, _sd = mean_profile(frame, column)
    return pct.tolist(), mean.tolist()


def build_profile_view(db_path: Path, grid, condition: str, design_a: tuple[str, str],
                       design_b: tuple[str, str], quantity: str, joint: str,
                       profile_cache: dict, compare_cache: dict) -> ProfileView:
    """Read (cached) and compare the profiles of A and B with ``calculator.profiles``."""
    from exopareto.calculator import phases, profiles
    from exopareto.app.widgets.profile_plot import DESIGN_COLORS, Curve, PhaseBand

    frames = {}
    for slot, design in (("A", design_a), ("B", design_b)):
        key = (grid.source, condition, *design)
        if key not in profile_cache:
            profile_cache[key] = profiles.load_profiles(db_path, grid.source, condition, *design)
        frames[slot] = profile_cache[key]
    name_a, name_b = ":".join(design_a), ":".join(design_b)
    pair = (grid.source, condition, design_a, design_b)
    if pair not in compare_cache:
        compare_cache[pair] = profiles.compare_frames(frames["A"], frames["B"], name_a, name_b)
    comp = compare_cache[pair]
    suffix, unit, what = QUANTITY_COLUMNS[quantity]
    column = f"{joint}_{suffix}"
    view = ProfileView(title=f"{joint} {what} {unit} (one leg, mean of trials)",
                       ylabel=f"{joint} {what} ({unit})")
    if not comp.available:
        view.message = f"{comp.message} ({grid.source}, {condition})"
        return view
    for slot, name in (("A", name_a), ("B", name_b)):
        x, y = _mean_curve(frames[slot], column)
        if any(v is not None for v in y):
            view.curves.append(Curve(f"{slot} {name}", x, [float("nan") if v is None else v for v in y],
                                     DESIGN_COLORS[slot]))
    if not view.curves:
        view.message = f"the source has no {column} profiles for A or B"
    toe = frames["A"]["toe_off_pct"].drop_nulls()
    toe_pct = float(toe.mean()) if toe.len() else phases.PERRY_TOE_OFF_PCT
    table = phases.phase_table(toe_pct)
    view.phases = [PhaseBand(PHASE_SHORT[name], lo, hi) for name, lo, hi in table]
    ranges = {name: f"{lo:.0f}–{hi:.0f}" for name, lo, hi in table}
    ranges["whole_cycle"] = "0–100"
    rm = comp.rmse
    view.rmse_headers = ["phase (% cycle)"] + [
        f"{QUANTITY_COLUMNS[q][2].split()[-1]} {QUANTITY_COLUMNS[q][1]}" for q in QUANTITY_ORDER] + ["n"]
    for ph in ("whole_cycle",) + tuple(phases.PHASES):
        row: list[object] = [f"{PHASE_SHORT[ph]:<5} {ranges[ph]}"]
        n = 0
        for q in QUANTITY_ORDER:
            col = f"{joint}_{QUANTITY_COLUMNS[q][0]}"
            hit = rm.filter((pl.col("quantity") == col) & (pl.col("phase") == ph)) if rm.height else rm
            if hit.height and hit["rmse_mean"][0] is not None:
                sd = hit["rmse_sd"][0]
                row.append(f"{hit['rmse_mean'][0]:.2f}" + ("" if sd is None else f"±{sd:.2f}"))
                n = max(n, int(hit["n_trials"][0]))
            else:
                row.append("–")
        row.append(str(n))
        view.rmse_rows.append(row)
    ptp = comp.peak_to_peak
    hit = ptp.filter(pl.col("quantity") == column) if ptp.height else ptp
    if hit.height and hit["ptp_diff_mean"][0] is not None:
        sd = hit["ptp_diff_sd"][0]
        row = ["peak-peak B−A"] + [""] * len(QUANTITY_ORDER) + [str(comp.n_trials)]
        row[1 + QUANTITY_ORDER.index(quantity)] = (f"{hit['ptp_diff_mean'][0]:+.2f}"
                                                   + ("" if sd is None else f"±{sd:.2f}"))
        view.rmse_rows.append(row)
    return view


# ---------------------------------------------------------------------------------------------
# main screen


@dataclass
class Timing:
    """Latency of the last recomputation (ms), for the status line and the benchmark."""

    evaluate_ms: float = 0.0
    table_ms: float = 0.0
    plot_ms: float = 0.0
    total_ms: float = 0.0
    done_at: float = 0.0         # time.perf_counter() when the table and plot were updated
    generation: int = 0
    history: list[float] = field(default_factory=list)


class MainScreen(Screen):
    """Inputs, table, Pareto plot, profile plot and RMSE table of one store."""

    BINDINGS = [
        Binding("question_mark", "app.help", "Help", key_display="?"),
        Binding("e", "export", "Export CSV"),
        Binding("t", "toggle_quantity", "Quantity"),
        Binding("j", "toggle_joint", "Hip/Knee"),
        Binding("p", "toggle_pareto", "Pareto axes"),
        Binding("c", "toggle_condition", "Condition"),
        Binding("i", "focus_inputs", "Inputs"),
        Binding("d", "focus_table", "Table"),
        Binding("escape", "focus_table", "Table", show=False),
        Binding("q", "app.quit", "Quit"),
    ]

    def __init__(self, db_path: Path, grid, sources: list[str], settings, view: ViewOptions,
                 export_dir: Path, **kwargs) -> None:
        super().__init__(**kwargs)
        self.db_path = Path(db_path)
        self.grid = grid
        self.sources = sources
        self.settings = settings
        self.view = view
        self.export_dir = Path(export_dir)
        self.results: pl.DataFrame | None = None
        self.timing = Timing()
        self.last_refusal: str | None = None
        self._profile_cache: dict[tuple, object] = {}
        self._compare_cache: dict[tuple, object] = {}

    # ---- composition ------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header(show_clock=False)
        with Horizontal(id="body"):
            yield InputsPanel(self.settings, self.sources, self.grid.source, id="inputs")
            with Vertical(id="right"):
                yield ConfigTable(id="table")
                with Horizontal(id="plots"):
                    yield ParetoPlot(id="pareto")
                    with Vertical(id="profile-box"):
                        yield ProfilePlot(id="profile")
                        yield Static("", id="profile-message")
                        yield RmseTable(id="rmse")
        yield Static("", id="status")
        yield Footer()

    @property
    def table(self) -> ConfigTable:
        return self.query_one("#table", ConfigTable)

    @property
    def inputs(self) -> InputsPanel:
        return self.query_one("#inputs", InputsPanel)

    def on_mount(self) -> None:
        self.app.sub_title = f"{self.db_path} · source {self.grid.source}"
        if self.view.sort:
            key, _, order = self.view.sort.partition(":")
            self.table.sort_by(key, descending=order == "desc")
        self.recompute()
        self._default_designs()
        self.refresh_profiles()
        self._update_status()
        self.table.focus()

    # ---- results ----------------------------------------------------------------------------
    def recompute(self) -> None:
        """Evaluate the grid for the current settings and update the table and Pareto plot."""
        from exopareto.calculator.core import evaluate

        t0 = time.perf_counter()
        frame = evaluate(self.grid, self.settings)
        t1 = time.perf_counter()
        self.results = frame
        table = self.table
        table.show_results(frame)
        t2 = time.perf_counter()
        self._draw_pareto()
        t3 = time.perf_counter()
        tm = self.timing
        tm.evaluate_ms, tm.table_ms, tm.plot_ms = (t1 - t0) * 1e3, (t2 - t1) * 1e3, (t3 - t2) * 1e3
        tm.total_ms = (t3 - t0) * 1e3
        tm.done_at = t3
        tm.generation += 1
        tm.history.append(tm.total_ms)
        self._update_status()

    def _draw_pareto(self) -> None:
        if self.results is not None:
            self.query_one("#pareto", ParetoPlot).show(
                self.results, self.designs, self.settings.condition,
                100.0 * self.settings.regen_efficiency, self.view.pareto)

    @property
    def designs(self) -> dict[str, tuple[str, str] | None]:
        return {"A": self.view.design_a, "B": self.view.design_b}

    def _default_designs(self) -> None:
        """Unless given, A = the bi-articular front design with the largest penalised reduction,
        B = the mono-articular design with the same limits (else the mono front's best)."""
        df = self.results
        if df is None:
            return
        for slot in ("design_a", "design_b"):  # a --set design that is not in the grid
            d = getattr(self.view, slot)
            if d is not None and not df.filter((pl.col("device") == d[0]) & (pl.col("label") == d[1])).height:
                self.notify(f"{slot}: {d[0]}:{d[1]} is not in the {self.settings.condition} grid of "
                            f"source {self.grid.source!r}; using the default", severity="warning")
                setattr(self.view, slot, None)
        if self.view.design_a and self.view.design_b:
            self._sync_designs()
            return

        def best(device: str) -> tuple[str, str] | None:
            sub = df.filter((pl.col("device") == device) & pl.col("front").fill_null(False))
            sub = sub.sort("reduction_penalised_pct_mean", descending=True, nulls_last=True)
            return (device, sub["label"][0]) if sub.height else None
        if self.view.design_a is None:
            self.view.design_a = best("bi") or best("mono")
        if self.view.design_b is None and self.view.design_a is not None:
            same = df.filter((pl.col("device") == "mono") & (pl.col("label") == self.view.design_a[1]))
            self.view.design_b = ("mono", self.view.design_a[1]) if same.height and \
                self.view.design_a[0] == "bi" else best("mono")
        self._sync_designs()

    def _sync_designs(self) -> None:
        table = self.table
        for slot, design in self.designs.items():
            if design is not None:
                table.designs[slot] = design
        if self.results is not None:
            table.show_results(self.results)
        self._draw_pareto()

    def _update_status(self, extra: str | None = None) -> None:
        tm = self.timing
        n = 0 if self.results is None else self.results.height
        a, b = self.view.design_a, self.view.design_b
        fmt = lambda d: "–" if d is None else f"{d[0]}:{d[1]}"  # noqa: E731
        parts = [f"{self.grid.source} · {self.settings.condition} · {n} configurations",
                 f"A {fmt(a)}  B {fmt(b)}"]
        if a is not None and b is not None and a != b:
            parts.append(self._difference_text(a, b))
        parts.append(f"{tm.total_ms:.1f} ms")
        text = "  │  ".join(parts)
        message = extra or self.last_refusal
        if message:
            text += f"  │  [b red]{message}[/]"
        self.query_one("#status", Static).update(text, layout=False)

    def _difference_text(self, a: tuple[str, str], b: tuple[str, str]) -> str:
        """B − A penalised reduction: mean ± SD over per-subject means, paired t-test (SPEC §5:
        per-subject means where a test needs independent samples)."""
        import math

        from exopareto.calculator.core import design_difference

        parts = []
        for quantity, name in (("reduction_pct", "red."), ("reduction_penalised_pct", "red.+pen")):
            try:
                d = design_difference(self.grid, self.settings, a, b, quantity)
            except Exception:  # noqa: BLE001 - a design missing from this condition: say nothing
                continue
            if not d["n_subjects"] or not math.isfinite(d["diff_mean"]):
                continue
            p = d["p"]
            ptxt = "–" if p is None or not math.isfinite(p) else f"{p:.2g}"
            parts.append(f"{name} {d['diff_mean']:+.1f}±{d['diff_sd']:.1f} (p={ptxt})")
            n = d["n_subjects"]
        if not parts:
            return "B−A: –"
        return f"B−A ({n} subj, paired) " + ", ".join(parts)

    # ---- messages from the widgets ----------------------------------------------------------
    def on_setting_edited(self, message: SettingEdited) -> None:
        message.stop()
        try:
            new = self.settings.replace(**{message.field: message.value})
        except (ValueError, TypeError) as exc:
            self.inputs.refuse(message.field, str(exc))
            self.last_refusal = f"refused {exc}; results are for the last valid inputs"
            self._update_status()
            return
        old = self.settings
        self.settings = new
        try:
            self.recompute()
        except Exception as exc:  # noqa: BLE001 - e.g. a condition the source lacks
            self.settings = old   # the last valid results stay on screen
            reason = f"{message.field}: cannot evaluate: {exc}"
            if message.field in SELECT_FIELDS:
                self.inputs.show_settings(old)
            else:
                self.inputs.refuse(message.field, reason)
            self.last_refusal = f"refused {reason}"
            self._update_status()
            self.notify(str(exc), title="Cannot show", severity="error")
            return
        self.last_refusal = None
        self.inputs.accept(new, message.field)
        self._update_status()
        if new.condition != old.condition:
            self.refresh_profiles()

    def on_input_refused(self, message: InputRefused) -> None:
        message.stop()
        self.last_refusal = f"refused {message.reason}; results are for the last valid inputs"
        self._update_status()

    def on_source_chosen(self, message: SourceChosen) -> None:
        message.stop()
        self.switch_source(message.source)

    def on_design_chosen(self, message: DesignChosen) -> None:
        message.stop()
        self.set_design(message.slot, message.device, message.label)

    # ---- operations (also used by the command palette and --set) -----------------------------
    def switch_source(self, source: str) -> None:
        from exopareto.calculator.core import load_grid

        if source == self.grid.source:
            return
        try:
            grid = load_grid(self.db_path, source)
            grid.condition(self.settings.condition)
        except Exception as exc:  # noqa: BLE001 - stay on the current source, say why
            self.notify(f"cannot load source {source!r}: {exc}", title="Source", severity="error")
            self.inputs.set_source(self.grid.source)
            return
        self.grid = grid
        self._profile_cache.clear()
        self._compare_cache.clear()
        self.app.sub_title = f"{self.db_path} · source {source}"
        self.inputs.set_source(source)
        self.recompute()
        self.refresh_profiles()

    def set_design(self, slot: str, device: str, label: str) -> None:
        if slot == "A":
            self.view.design_a = (device, label)
        else:
            self.view.design_b = (device, label)
        self.table.set_design(slot, device, label)
        self._draw_pareto()
        self._update_status()
        self.refresh_profiles()

    def refresh_profiles(self) -> None:
        """Redraw the profile plot and the RMSE table for designs A and B."""
        plot = self.query_one("#profile", ProfilePlot)
        rmse = self.query_one("#rmse", RmseTable)
        q, j = self.view.quantity, self.view.joint
        a, b = self.view.design_a, self.view.design_b
        fmt = lambda d: "–" if d is None else f"{d[0]}:{d[1]}"  # noqa: E731
        plot.border_title = (f"Profiles [#5c9cff]A {fmt(a)}[/] vs [#ff5f5f]B {fmt(b)}[/] · "
                             f"{j} {QUANTITY_COLUMNS[q][2]}")
        if not self.grid.has_profiles:
            msg = (f"Source '{self.grid.source}' has no gait-cycle profiles in this store "
                   "(scalars only), so there is no profile plot and no RMSE by phase. Profiles "
                   "come with grids built by `solver build-db`.")
            self._profile_message(msg)
            rmse.show_message(msg)
            return
        if a is None or b is None:
            msg = "Pick design A and B in the table with a / b."
            self._profile_message(msg)
            rmse.show_message(msg)
            return
        try:
            view = build_profile_view(self.db_path, self.grid, self.settings.condition, a, b, q, j,
                                       self._profile_cache, self._compare_cache)
        except Exception as exc:  # noqa: BLE001 - a failed read must not kill the screen
            self._profile_message(f"profiles unavailable: {exc}")
            rmse.show_message(f"profiles unavailable: {exc}")
            return
        if view.message:
            self._profile_message(view.message)
        else:
            self._profile_message(None)
            plot.show(view.curves, view.phases, view.title, view.ylabel)
        if view.rmse_rows:
            rmse.show_rows(view.rmse_headers, view.rmse_rows)
        else:
            rmse.show_message(view.message or "no RMSE")

    def _profile_message(self, message: str | None) -> None:
        """Show ``message`` in place of the profile plot (None: show the plot)."""
        plot = self.query_one("#profile", ProfilePlot)
        box = self.query_one("#profile-message", Static)
        plot.message = message
        box.update(message or "")
        box.display = message is not None
        plot.display = message is None
        box.border_title = plot.border_title

    # ---- actions ----------------------------------------------------------------------------
    def action_export(self) -> None:
        frame = self.table.shown_frame
        if frame is None:
            self.notify("nothing to export", severity="warning")
            return
        path = export_path(self.export_dir, self.grid.source, self.settings.condition)
        meta = {"store": str(self.db_path), "source": self.grid.source,
                "condition": self.settings.condition,
                "sorted_by": (self.table.sort_key or "calculator order")
                + (" (descending)" if self.table.sort_key and self.table.sort_descending else ""),
                "design_a": ":".join(self.view.design_a or ("-",)),
                "design_b": ":".join(self.view.design_b or ("-",)),
                "exported_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
        try:
            export_csv(path, frame, self.settings, meta)
        except OSError as exc:
            self.notify(f"cannot write {path}: {exc}", title="Export", severity="error")
            return
        self.last_export = path
        self.notify(f"{frame.height} rows → {path}", title="Exported table")

    def action_toggle_quantity(self) -> None:
        i = QUANTITY_ORDER.index(self.view.quantity)
        self.view.quantity = QUANTITY_ORDER[(i + 1) % len(QUANTITY_ORDER)]
        self.refresh_profiles()

    def action_toggle_joint(self) -> None:
        self.view.joint = "knee" if self.view.joint == "hip" else "hip"
        self.refresh_profiles()

    def action_toggle_pareto(self) -> None:
        self.view.pareto = "raw" if self.view.pareto == "penalised" else "penalised"
        self._draw_pareto()

    def action_toggle_condition(self) -> None:
        other = "loaded" if self.settings.condition == "noload" else "noload"
        self.post_message(SettingEdited("condition", other))
        self.inputs.show_settings(dataclasses.replace(self.settings, condition=other))

    def action_focus_inputs(self) -> None:
        self.query("#inputs Input").first().focus()

    def action_focus_table(self) -> None:
        self.table.focus()

    def apply_settings(self, settings) -> None:
        """Replace all settings at once (palette 'reset'), updating the fields."""
        self.settings = settings.validate()
        self.inputs.show_settings(settings)
        self.recompute()
        self.refresh_profiles()


# ---------------------------------------------------------------------------------------------
# the app


class ExoParetoApp(App):
    """``exopareto``: the design calculator over one store."""

    TITLE = "exopareto"
    CSS_PATH = "app.tcss"
    BINDINGS = [
        Binding("question_mark", "help", "Help", key_display="?", show=False),
        Binding("ctrl+q", "quit", "Quit", show=False),
    ]

    def __init__(self, db_path: Path | str | None = None, overrides: dict[str, str] | None = None,
                 export_dir: Path | str | None = None) -> None:
        super().__init__()
        from exopareto.store import default_db_path

        self.db_path = Path(db_path) if db_path is not None else default_db_path()
        self.overrides = dict(overrides or {})
        self.export_dir = Path(export_dir) if export_dir is not None else Path.cwd()
        self.problem: StoreProblem | None = None
        self.main: MainScreen | None = None

    def on_mount(self) -> None:
        self.push_screen(self._make_screen())

    def _make_screen(self) -> Screen:
        """The main screen, or the message screen saying why the store cannot be shown."""
        self.main = None
        self.problem = check_store(self.db_path)
        if self.problem is not None:
            return StoreErrorScreen(self.problem)
        try:
            return self._load_main()
        except Exception as exc:  # noqa: BLE001 - never a traceback for a store problem
            self.problem = StoreProblem("unreadable", str(self.db_path), "The store cannot be read",
                                        f"{type(exc).__name__}: {exc}", build_commands(self.db_path))
            return StoreErrorScreen(self.problem)

    def _load_main(self) -> MainScreen:
        from exopareto.calculator.core import evaluate, list_sources, load_grid
        from exopareto.calculator.settings import Settings

        settings, view = apply_overrides(Settings(), self.overrides)
        sources = list_sources(self.db_path)
        source = view.source or ("exopareto" if "exopareto" in sources else sources[0])
        if source not in sources:
            raise ValueError(f"source: {source!r} is not in the store (sources: {', '.join(sources)})")
        grid = load_grid(self.db_path, source)
        if not grid.conditions:
            raise ValueError(f"source {source!r} has no assisted simulations")
        if settings.condition not in grid.conditions:
            settings = dataclasses.replace(settings, condition=next(iter(grid.conditions)))
        evaluate(grid, settings)  # fail here (→ message screen), not inside the mounted screen
        self.main = MainScreen(self.db_path, grid, sources, settings, view, self.export_dir)
        return self.main

    def recheck_store(self) -> None:
        """Called by the message screen: open the main screen if the store is now readable."""
        screen = self._make_screen()
        if isinstance(screen, MainScreen):
            self.switch_screen(screen)
        elif isinstance(self.screen, StoreErrorScreen) and self.screen.problem != self.problem:
            self.switch_screen(screen)

    def action_help(self) -> None:
        if not isinstance(self.screen, HelpScreen):
            self.push_screen(HelpScreen())

    # ---- command palette --------------------------------------------------------------------
    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        yield from super().get_system_commands(screen)
        yield SystemCommand("Help", "Key bindings, inputs and units", self.action_help)
        main = screen if isinstance(screen, MainScreen) else None
        if main is None:
            return
        yield SystemCommand("Export table to CSV", "Write the current table (with settings) to "
                            f"{main.export_dir}", main.action_export)
        yield SystemCommand("Toggle profile quantity", "Torque ↔ power", main.action_toggle_quantity)
        yield SystemCommand("Toggle profile actuator", "Hip ↔ knee", main.action_toggle_joint)
        yield SystemCommand("Switch condition", "No load ↔ loaded", main.action_toggle_condition)
        yield SystemCommand("Reset inputs to defaults", "All settings back to the SPEC defaults",
                            lambda: main.apply_settings(type(main.settings)(condition=main.settings.condition)))
        for slot in ("A", "B"):
            yield SystemCommand(f"Pick design {slot}", "The table row under the cursor",
                                lambda s=slot: main.table.action_pick(s))
        for col in TABLE_COLUMNS:
            if col.key == "mark":
                continue
            yield SystemCommand(f"Sort by {col.header}", f"Sort the table by {col.value} "
                                "(again: reverse)", lambda k=col.key: main.table.sort_by(k))
        for source in main.sources:
            if source != main.grid.source:
                yield SystemCommand(f"Use source {source}", "Load another grid of the store",
                                    lambda s=source: main.switch_source(s))
