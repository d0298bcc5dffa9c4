"""Messages the app's widgets send each other (through the app, never by reaching into each other).

Data flows: the inputs panel posts :class:`SettingEdited` / :class:`SourceChosen` /
:class:`InputRefused`; the app turns them into a new ``calculator.settings.Settings`` (it owns the
only copy), runs the calculator (``calculator.chain.run_model``) once and hands the result to the
table and the plots.
The configuration table posts :class:`DesignChosen` when the user picks design A or B.
"""

from __future__ import annotations

from textual.message import Message


class SettingEdited(Message):
    """A field of the inputs panel holds a new, parseable value.

    ``field`` is the name of a ``Settings`` field; ``value`` is already converted to the field's
    type (float, str or None for "auto"). The app still runs ``Settings.validate()``, which may
    refuse it (then the panel is told through ``InputsPanel.refuse``).
    """

    def __init__(self, field: str, value: object) -> None:
        super().__init__()
        self.field = field
        self.value = value


class InputRefused(Message):
    """The text typed into a field cannot be used (not a number, out of range…)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__()
        self.field = field
        self.reason = reason


class SourceChosen(Message):
    """The user picked another grid source of the store ('exopareto', 'reference', …)."""

    def __init__(self, source: str) -> None:
        super().__init__()
        self.source = source


class DesignChosen(Message):
    """The user picked a configuration as design ``slot`` ('A' or 'B') for the profile comparison."""

    def __init__(self, slot: str, device: str, label: str) -> None:
        super().__init__()
        self.slot = slot
        self.device = device
        self.label = label
