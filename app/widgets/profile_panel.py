"""The profile comparison panel: profile plot (or a message in its place) above the RMSE table.

It shows a :class:`~exopareto.app.profile_view.ProfileView` built by the app's non-UI module
:mod:`exopareto.app.profile_view`; it computes nothing.
"""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Vertical
from textual.widgets import Static

from exopareto.app.profile_view import ProfileView
from exopareto.app.widgets.profile_plot import ProfilePlot
from exopareto.app.widgets.rmse_table import RmseTable


class ProfilePanel(Vertical):
    """Profile plot ``#profile``, message box ``#profile-message`` and RMSE table ``#rmse``."""

    def compose(self) -> ComposeResult:
        yield ProfilePlot(id="profile")
        yield Static("", id="profile-message")
        yield RmseTable(id="rmse")

    def show(self, view: ProfileView, title: str) -> None:
        """Draw ``view`` under the border title ``title`` (Rich markup)."""
        plot, rmse = self.query_one("#profile", ProfilePlot), self.query_one("#rmse", RmseTable)
        plot.border_title = title
        self._message(plot, view.message)
        if view.message is None:
            plot.show(view.curves, view.phases, view.title, view.ylabel)
        if view.rmse_rows:
            rmse.show_rows(view.rmse_headers, view.rmse_rows)
        else:
            rmse.show_message(view.message or "no RMSE")

    def _message(self, plot: ProfilePlot, message: str | None) -> None:
        """Show ``message`` in place of the profile plot (None: show the plot)."""
        box = self.query_one("#profile-message", Static)
        plot.message = message
        box.update(message or "")
        box.display, plot.display = message is not None, message is None
        box.border_title = plot.border_title
