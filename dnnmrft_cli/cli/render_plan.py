"""The table of a ``plan`` result (:class:`~dnnmrft_cli.identification.plan.Plan`)."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

from dnnmrft_cli.cli.output import markup
from dnnmrft_cli.cli.render_tuning import number
from dnnmrft_cli.identification.plan import LoopPlan, Plan, parameter_lines

__all__ = ["print_plan"]

_SHORT_UNIT = {"normalised command": "norm.", "m/s^2": "m/s^2"}


def _rows(p: LoopPlan) -> dict[str, str]:
    return {
        "beta": number(p.beta),
        "h": number(p.h, 3),
        "h unit": _SHORT_UNIT.get(p.h_unit, p.h_unit),
        "target amplitude": f"{number(p.target_amplitude, 3)} {p.unit}",
        "period [s]": number(p.period_s, 3),
        "hold [ms]": number(p.hold_s * 1e3, 3),
        "confirm [ms]": number(p.confirm_s * 1e3, 3),
        "confirm samples": f"{p.confirm_samples} @ {number(p.controller_rate_hz)} Hz",
        "  at the log rate": f"{number(p.confirm_log_samples, 3)} @ {number(p.log_rate_hz)} Hz",
        "min cycles": str(p.min_cycles),
        "min test [s]": number(p.min_test_s, 3),
        "process": p.process_source,
    }


def print_plan(result: Plan) -> None:
    """Loops side by side, then where beta and h come from, then parameter lines."""
    console = Console()
    if not result.loops:
        console.print("no loop to plan")
        return
    table = Table(title="dnnmrft plan: the MRFT test of each loop")
    table.add_column("")
    for p in result.loops:
        table.add_column(markup(p.loop), justify="right")
    rows = [_rows(p) for p in result.loops]
    for label in rows[0]:
        table.add_row(markup(label), *(markup(r[label]) for r in rows))
    console.print(table)
    for p in result.loops:
        console.print(
            markup(f"{p.loop}: beta from {p.beta_source}; h for |G(jW0)| = {p.gain:.4g} of the "
                   f"{p.process_source} process, scale s = {p.scale:.4g} ({p.scale_source})")
        )  # fmt: skip
    console.print(
        "h: relay amplitude; hold: no switch this long after one; confirm: an extremum "
        "counts after this long; min test: min cycles at the period"
    )
    for style, title in (("px4", "PX4-style"), ("ardupilot", "ArduPilot-style")):
        console.print(
            f"{title} lines (suggested names for an MRFT-capable firmware, not stock parameters):"
        )
        for p in result.loops:
            for line in parameter_lines(p, style):
                console.print(markup(f"  {line}"))
