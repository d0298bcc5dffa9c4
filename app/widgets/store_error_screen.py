"""Full-screen message for a store the app cannot read (missing, empty, other schema, rebuilding).

Shows what is wrong and the command that would build the store; ``r`` re-checks (a store being
rebuilt is re-checked every few seconds by itself), ``q`` quits. The app decides what the problem
is (:func:`exopareto.app.store_check.check_store`); this screen only shows it.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Center, Vertical
from textual.screen import Screen
from textual.widgets import Footer, Static

from exopareto.app.store_check import StoreProblem  # noqa: F401 - re-exported

RECHECK_EVERY_S = 2.0  #: re-check interval while another process rebuilds the store


class StoreErrorScreen(Screen):
    """The message screen shown instead of the main screen."""

    BINDINGS = [
        Binding("r", "recheck", "Re-check store"),
        Binding("q", "app.quit", "Quit"),
        Binding("question_mark", "app.help", "Help", key_display="?"),
    ]

    def __init__(self, problem: StoreProblem, **kwargs) -> None:
        super().__init__(**kwargs)
        self.problem = problem

    def compose(self) -> ComposeResult:
        p = self.problem
        with Center():
            with Vertical(id="store-error-box"):
                yield Static(f"[b]{p.title}[/b]", id="store-error-title", markup=True)
                yield Static(f"Store: {p.db_path}", id="store-error-path", markup=False)
                yield Static(p.detail, id="store-error-detail", markup=False)
                if p.commands:
                    yield Static("Build it with one of:", classes="store-error-hint")
                    for cmd in p.commands:
                        yield Static(f"  $ {cmd}", classes="store-error-command", markup=False)
                yield Static("Press r to re-check, q to quit. The store path comes from --db, "
                             "else $EXOPARETO_DB, else ./exopareto.duckdb.",
                             classes="store-error-hint", markup=False)
        yield Footer()

    def on_mount(self) -> None:
        if self.problem.kind == "rebuilding":
            self.set_interval(RECHECK_EVERY_S, self.action_recheck)

    def action_recheck(self) -> None:
        self.app.recheck_store()
