"""Tables of ``tune`` and ``margins`` results (the objects of ``tuning.results``)."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.table import Table

from dnnmrft_cli.cli.output import markup
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.bounds import Bound
from dnnmrft_cli.tuning.margins import StabilityMargins
from dnnmrft_cli.tuning.results import LoopMargins, Margins, Tuning, WorkspaceTuning

__all__ = ["number", "print_margins", "print_tuning", "print_workspace_tuning", "process_text"]

_UNITS = {"K": "", "T_prop": " s", "T1": " s", "T2": " s", "tau": " s"}
_GAIN_UNITS = {"kp": "[u/y]", "ki": "[u/(y s)]", "kd": "[u s/y]"}
_MARGIN_ROWS = (
    ("stable", "stable", ""),
    ("gain margin", "gain_margin", "[-]"),
    ("phase margin", "phase_margin_deg", "[deg]"),
    ("gain crossover", "gain_crossover_rad_s", "[rad/s]"),
    ("phase crossover", "phase_crossover_rad_s", "[rad/s]"),
    ("delay margin", "delay_margin_s", "[s]"),
)


def number(value: object, digits: int = 4) -> str:
    """A number for a table: ``-`` for none or non-finite, ``yes``/``NO`` for booleans."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, int | float):
        text = f"{value:.{digits}g}"
        return "-" if text in ("nan", "inf", "-inf") else text
    return str(value)


def process_text(process: InnerProcess | LateralProcess) -> str:
    """``K=68, T_prop=0.064 s, ...``."""
    values = process.to_dict()
    parts = [f"{k}={number(v)}{_UNITS.get(k, '')}" for k, v in values.items() if k != "kind"]
    return ", ".join(parts)


def _margin_rows(table: Table, margins: list[StabilityMargins]) -> None:
    for label, attr, unit in _MARGIN_ROWS:
        label_text = markup(f"{label} {unit}".strip())
        table.add_row(label_text, *(number(getattr(m, attr)) for m in margins))


def _bound_text(bound: Bound | None) -> str:
    """``>= 1.41 (1.41-1.73)``: the one-sided 95 % bound and the 90 % interval."""
    if bound is None:
        return "-"
    lo, hi = bound.interval_90
    return f">= {number(bound.lower_95, 3)} ({number(lo, 3)}-{number(hi, 3)})"


def _bound_rows(table: Table, columns: tuple[Tuning, ...]) -> None:
    if all(c.bounds is None for c in columns):
        return
    table.add_row(
        markup("GM, 95 % bound (90 %)"),
        *(_bound_text(None if c.bounds is None else c.bounds.gain_margin) for c in columns),
    )
    table.add_row(
        markup("PM [deg], 95 % bound (90 %)"),
        *(_bound_text(None if c.bounds is None else c.bounds.phase_margin_deg) for c in columns),
    )
    robust = [c.robustness for c in columns]
    if any(r is not None for r in robust):
        table.add_row(
            "held over the set at",
            *("-" if r is None else f"{r.confidence:g}" + ("" if r.met else " (NOT met)")
              for r in robust),
        )  # fmt: skip
        table.add_row(
            markup("robustness cost: ISE vs nominal [%]"),
            *("-" if r is None else number(r.ise_increase_pct, 3) for r in robust),
        )


def print_tuning(result: Tuning, saved: Path | None) -> None:
    """A table of one tuning result (inner and outer loop side by side for a cascade)."""
    console = Console()
    columns = result.loops
    table = Table(title=markup(f"dnnmrft tune: {result.loop} ({result.structure})"))
    table.add_column("")
    for c in columns:
        table.add_column(markup(f"{c.loop} ({c.structure})"), justify="right")
    table.add_row("process", *(markup(process_text(c.process)) for c in columns))
    table.add_row("controller", *(markup(c.controller.describe()) for c in columns))
    for gain, unit in _GAIN_UNITS.items():
        gains = (number(getattr(c.gains, gain), 6) for c in columns)
        table.add_row(markup(f"{gain} {unit}"), *gains)
    _margin_rows(table, [c.margins for c in columns])
    _bound_rows(table, columns)
    table.add_row("reference", *(markup(f"unit {c.reference}") for c in columns))
    table.add_row(markup("ISE [y^2 s]"), *(number(c.cost.ise) for c in columns))
    increase = (number(c.cost.ise_increase_pct, 3) for c in columns)
    table.add_row(markup("ISE increase [%]"), *increase)
    console.print(table)
    curve = result.tradeoff
    if curve is not None:
        trade = Table(title="performance-robustness trade-off (tuned loop)")
        for label in ("min gain margin [-]", "gain margin [-]", "phase margin [deg]"):
            trade.add_column(markup(label), justify="right")
        trade.add_column(markup("ISE increase [%]"), justify="right")
        tracking = curve.tracking
        if tracking is not None:
            trade.add_column(markup("RMSE [cm]"), justify="right")
            trade.add_column(markup("RMSE increase [%]"), justify="right")
        for i, row in enumerate(
            zip(
                curve.min_gain_margin,
                curve.gain_margin,
                curve.phase_margin_deg,
                curve.ise_increase_pct,
                strict=True,
            )
        ):
            cells = [number(float(v)) for v in row]
            if tracking is not None:
                rmse = tracking.rmse_m[i]
                cells += [
                    "-" if rmse is None else number(100.0 * rmse),
                    number(tracking.rmse_increase_pct[i]),
                ]
            trade.add_row(*cells)
        console.print(trade)
        if tracking is not None:
            base = tracking.unconstrained_rmse_m
            console.print(
                markup(
                    f"RMSE predicted on the {tracking.trajectory} ({tracking.vehicle}); "
                    f"unconstrained {'-' if base is None else number(100.0 * base)} cm; "
                    f"this tuning {number(tracking.chosen_rmse_increase_pct)} % more"
                )
            )
    console.print("gains: u = kp e + ki integral(e) - kd dy/dt, in the log's units")
    if saved is not None:
        console.print(markup(f"saved: {saved}"))


def print_margins(result: Margins) -> None:
    """A table of predicted margins."""
    console = Console()
    columns: tuple[LoopMargins | Margins, ...] = result.loops
    table = Table(title=markup(f"dnnmrft margins: {result.loop}"))
    table.add_column("")
    for c in columns:
        table.add_column(markup(c.loop), justify="right")
    table.add_row("process", *(markup(process_text(c.process)) for c in columns))
    table.add_row("controller", *(markup(c.controller.describe()) for c in columns))
    for gain, unit in _GAIN_UNITS.items():
        gains = (number(getattr(c.gains, gain), 6) for c in columns)
        table.add_row(markup(f"{gain} {unit}"), *gains)
    _margin_rows(table, [c.margins for c in columns])
    console.print(table)


def _short(controller: DigitalController) -> str:
    """``500`` (measured derivative), ``500 d`` (difference), ``-`` (continuous)."""
    if controller.rate_hz is None:
        return "-"
    return f"{controller.rate_hz:g}" + (" d" if controller.derivative == "difference" else "")


def print_workspace_tuning(result: WorkspaceTuning, saved: list[Path]) -> None:
    """One row per tuned loop of a workspace (a cascade's inner loop on the row above it)."""
    console = Console()
    table = Table(title=f"dnnmrft tune: every loop identified in {markup(result.workspace)}")
    table.add_column("loop")
    table.add_column("structure")
    for label in (*_GAIN_UNITS, "GM", "GM 95 %", "PM [deg]", "PM 95 %", "ISE +%", "Hz"):
        table.add_column(markup(label), justify="right")
    for tuning in result.loops:
        for column in tuning.loops:
            name = column.loop if column is tuning else f"{column.loop} (in {tuning.loop})"
            table.add_row(
                markup(name),
                markup(column.structure),
                *(number(getattr(column.gains, g), 5) for g in _GAIN_UNITS),
                number(column.margins.gain_margin),
                "-" if column.bounds is None else number(column.bounds.gain_margin.lower_95, 3),
                number(column.margins.phase_margin_deg),
                "-"
                if column.bounds is None
                else number(column.bounds.phase_margin_deg.lower_95, 3),
                number(column.cost.ise_increase_pct, 3),
                _short(column.controller),
            )
    console.print(table)
    units = ", ".join(f"{g} {u}" for g, u in _GAIN_UNITS.items())
    console.print(markup(f"gains: u = kp e + ki integral(e) - kd dy/dt ({units}, log units)"))
    console.print(
        "GM, PM: gain and phase margin (95 %: the one-sided 95 % lower bound over the models "
        "the test allows); ISE +%: cost of the margin constraints; Hz: the controller's "
        "rate (d: a differenced derivative; -: continuous)"
    )
    for path in saved:
        console.print(markup(f"saved: {path}"))
