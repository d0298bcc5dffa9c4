"""Help screen (``?``): key bindings, inputs and their units, what the table and plots show."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Markdown

from exopareto.calculator.parameters import PARAMETERS, PLACEMENT_FIELDS, group_parameters

_HELP = """\
# exopareto — hip–knee exoskeleton design calculator

Every change of an input recomputes the table, the Pareto plot and the profile comparison at
once from the stored grid (`calculator.chain.DesignChain`; the solver is never re-run).

## Keys

| key | action |
|---|---|
| `↑` `↓` `PgUp` `PgDn` | move in the table |
| `a` / `b` | pick the row under the cursor as design **A** / **B** (profile plot, RMSE table) |
| `s` / `r` | sort by the next column / reverse the order (or click a header) |
| `v` | table filter: all → fronts only → neighbourhoods of A and B → mono → bi (a fine grid holds 100 rows at a time, a page more when you scroll to the end; unsorted, the fronts and A's and B's neighbourhoods come first) |
| `t` | profile plot and RMSE: actuator torque → power → muscle-generated moment → joint reaction force |
| `j` | profile plot and RMSE: hip ↔ knee actuator (reactions: hip → knee → patellofemoral joint) |
| `p` | Pareto plot: R unp (penalty, regeneration) → R net → raw (no penalty, mean abs power) |
| `i` | jump to the inputs panel; `Tab` / `Shift+Tab` move between fields |
| `d` / `Esc` | jump to the table |
| `c` | switch condition (no load ↔ loaded) |
| `m` | mark / unmark the row under the cursor for the Tukey matrix |
| `k` | Tukey matrix of the marked rows (repeated-measures ANOVA + Tukey HSD, p < 0.05) of the sort column's quantity (default: reduction vs unpowered; `n` cycles), and each front's members not significantly different from its best (≈) |
| `e` | export the current table to CSV (settings in `#` comment lines) |
| `f` | write the current view's figures (png + `figures.md`; docs/figures.md) into the export dir |
| `ctrl+p` | command palette (all of the above and more) |
| `?` | this help; `Esc` closes it |
| `q` / `ctrl+q` | quit |

{inputs}
Values that do not parse or are out of range are refused in the field (red, with the reason);
the last valid results stay on screen.

## Table

One row per device × label of the condition. ★ = non-dominated within its device (higher
reduction and lower power, with the mass/inertia penalty and regeneration); ◆ = non-dominated
across both devices. A / B mark the chosen designs. Limits ∞ = ideal (unlimited) device. Values
are mean±SD over trials.

Designs A and B are pinned as the first two rows (they stay there whatever the sort or scroll)
and appear again, marked, in the full list.

## Reading the numbers

* **Three reductions, three baselines.** `Red %`: vs walking without a device, no penalty.
  `R unp %` (the reference study's): vs walking with the device worn *unpowered* — the mass and
  inertia penalty ΔMC (Browning et al. 2007) only enlarges the denominator, so it stays positive.
  `R net %`: vs walking without a device with ΔMC subtracted, 100·(U − A − ΔMC)/U.
* **The `ideal` rows** are the unlimited-torque devices: a reference, not a design (never on a
  front, not plotted). The columns that need hardware (N, Loss, R unp, R net, MAF) price them as
  if built with the motor of the inputs: N = the trial's peak actuator torque / motor peak torque,
  the largest N of the table, so the largest reflected rotor inertia I_m·N² and penalty. That is
  why an ideal row can show a lower R unp than torque-limited designs and a strongly negative R net.
* **Why R net is negative.** With small motors geared up 15–35× the reflected inertia I_m·N² on the
  legs costs more metabolic power (ΔMC) than the assistance saves; lower the rotor inertia, the
  extra motor mass or the ratio N and it rises. The legend under the table counts the rows.
* **Why the MAF is negative.** The metabolic augmentation factor (Mooney et al. 2014) is the
  positive power delivered to the wearer divided by the muscle efficiency η_m = 0.41, minus the
  carrying cost of the device's mass (β·m) and inertia (γ·I) and the dissipated power; MAF < 0
  means carrying the device costs more than its positive work is worth.
* **Penalised and raw rankings can disagree.** `Red %` ignores the device's mass; `R unp` and the
  default Pareto axis charge it. The mono device carries its knee motor on the leg (knee, thigh or
  shank placement), the bi device both motors on the waist, so the penalty is larger for mono:
  mono can save more without the penalty while bi wins with it. The status line gives B − A for
  both (paired over subjects); the legend says when A and B swap order.
* **n = 1.** With one subject (or one trial) there is no SD and no paired test: the status line
  says "n = 1" instead of ±.

## Plots

* **Pareto**: R unp % (the study's penalised reduction) vs device power with regeneration (W/kg);
  `p` cycles to R net % and to the raw reduction vs mean absolute power (the plot's title names
  the y axis, the label under it the x axis); A and B are labelled with their names; each device's front is drawn as a line (ideal devices
  are not plotted: they are unbounded references).
* **Profiles**: mean over trials of design A and B (torque N·m, power W or muscle moment N·m,
  one leg), with Perry's gait-phase boundaries scaled to the trials' toe-off (LR, MSt, TSt, PSw,
  ISw, MSw, TSw; named on the x axis); below, the RMSE between A and B (mean±SD over trials) over
  the cycle and per phase — every number is a difference between the two designs, not a value of
  either — and the peak-to-peak difference B−A.
* **Joint reactions** (`t` to the reaction quantity): the table of peak changes per phase replaces
  the RMSE table: for each direction — PD proximal–distal (compression at hip and knee), AP
  anterior–posterior (compression at the patella), ML medial–lateral — A's and B's % change of the
  peak against the unassisted trial, and B − A in percentage points.
"""


def inputs_markdown() -> str:
    """The "Inputs" section, generated from the calculator's parameter table (labels, help,
    bounds in the units the fields are typed in)."""
    lines = ["## Inputs (units)", "",
             "* **Grid source**: which stored grid to use (`exopareto` = our solver, `reference` = imported)."]
    for p in group_parameters("main"):
        bounds = "" if p.kind == "choice" else f" ({p.bounds_text(p.display_scale)}"
        bounds += "" if p.kind != "auto_float" else ", or `auto`"
        bounds += ")" if bounds else ""
        lines.append(f"* **{p.label}**{bounds}: {p.help}.")
    units = ", ".join(f"{label}" for _s, _u, label, _h in PLACEMENT_FIELDS)
    bound = PARAMETERS[f"bi_{PLACEMENT_FIELDS[0][0]}"].bounds_text()
    lines.append(f"* **Placement rows** (bi and each mono placement, per side; both sides count): "
                 f"{units} ({bound}).")
    return "\n".join(lines) + "\n\n"


HELP_MARKDOWN = _HELP.replace("{inputs}\n", inputs_markdown())


class HelpScreen(ModalScreen):
    """Modal help; closes with Esc, ? or q."""

    BINDINGS = [
        Binding("escape", "dismiss", "Close"),
        Binding("question_mark", "dismiss", "Close", key_display="?", show=False),
        Binding("q", "dismiss", "Close", show=False),
    ]

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help-box"):
            yield Markdown(HELP_MARKDOWN)
