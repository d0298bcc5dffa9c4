"""Key bindings of the app and its main screen, and the command palette's entries (ctrl+p)."""

from __future__ import annotations

from typing import Iterable

from textual.app import SystemCommand
from textual.binding import Binding

from exopareto.app.table_columns import COLUMNS as TABLE_COLUMNS

#: Keys of :class:`exopareto.app.app.MainScreen` (docs/app.md, "Keys").
MAIN_SCREEN_BINDINGS = [
    Binding("question_mark", "app.help", "Help", key_display="?"),
    Binding("e", "export", "Export CSV"),
    Binding("f", "figures", "Figures"),
    Binding("t", "toggle_quantity", "Quantity"),
    Binding("j", "toggle_joint", "Joint"),
    Binding("p", "toggle_pareto", "Pareto axes"),
    Binding("c", "toggle_condition", "Condition"),
    Binding("m", "mark", "Mark row"),
    Binding("k", "tukey", "Tukey matrix"),
    Binding("o", "design", "Design optimiser"),
    Binding("i", "focus_inputs", "Inputs"),
    Binding("d", "focus_table", "Table"),
    Binding("escape", "focus_table", "Table", show=False),
    Binding("q", "app.quit", "Quit"),
]
#: Keys of :class:`exopareto.app.app.ExoParetoApp` on every screen.
APP_BINDINGS = [
    Binding("question_mark", "help", "Help", key_display="?", show=False),
    Binding("ctrl+q", "quit", "Quit", show=False),
]


def main_screen_commands(main) -> Iterable[SystemCommand]:
    """Palette entries acting on ``main`` (an :class:`exopareto.app.app.MainScreen`)."""
    yield SystemCommand("Export table to CSV", "Write the current table (with settings) to "
                        f"{main.export_dir}", main.action_export)
    yield SystemCommand("Write figures", "The current view's figures (png, with figures.md) into "
                        f"{main.export_dir}", main.action_figures)
    yield SystemCommand("Toggle profile quantity", "Torque → power → muscle moment → joint reaction",
                        main.action_toggle_quantity)
    yield SystemCommand("Toggle profile joint", "Hip ↔ knee (reaction: hip → knee → patellofemoral)",
                        main.action_toggle_joint)
    yield SystemCommand("Switch condition", "No load ↔ loaded", main.action_toggle_condition)
    yield SystemCommand("Reset inputs to defaults", "All settings back to the parameter table's defaults",
                        lambda: main.apply_settings(type(main.settings)(condition=main.settings.condition)))
    yield SystemCommand("Mark / unmark the row", "Add the design under the cursor to the Tukey comparison (m)",
                        main.action_mark)
    yield SystemCommand("Tukey matrix of the marked rows", "Repeated-measures ANOVA + Tukey HSD of the "
                        "marked designs; fronts' members not significantly different from the best (k)",
                        main.action_tukey)
    yield SystemCommand("Clear the marks", "Unmark every row", main.action_clear_marks)
    yield SystemCommand("Design optimiser", "Best designs over motor × ratio × placement at the current "
                        "settings, and the per-subject robustness of A and B (o)", main.action_design)
    for slot in ("A", "B"):
        yield SystemCommand(f"Pick design {slot}", "The table row under the cursor",
                            lambda s=slot: main.table.action_pick(s))
    for col in TABLE_COLUMNS:
        if col.key != "mark":
            yield SystemCommand(f"Sort by {col.header}", f"Sort the table by {col.value} "
                                "(again: reverse)", lambda k=col.key: main.table.sort_by(k))
    from exopareto.app.table_order import FILTERS

    for name, what in FILTERS.items():
        yield SystemCommand(f"Table filter: {what}", "Which configurations the table shows (v cycles)",
                            lambda n=name: main.table.set_filter(n))
    for source in main.sources:
        if source != main.grid.source:
            yield SystemCommand(f"Use source {source}", "Load another grid of the store",
                                lambda s=source: main.switch_source(s))
