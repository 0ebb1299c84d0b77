"""Tables for people; JSON for programs (the commands print one or the other)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

__all__ = ["print_margins", "print_tuning"]

_PROCESS_UNITS = {"K": "", "T_prop": "s", "T1": "s", "T2": "s", "tau": "s"}


def _num(value: object, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "NO"
    if isinstance(value, (int, float)):
        return f"{value:.{digits}g}"
    return str(value)


def _process_text(process: dict[str, Any]) -> str:
    parts = [f"{k}={_num(v)}{_PROCESS_UNITS.get(k, '')}" for k, v in process.items() if k != "kind"]
    return ", ".join(parts)


def _margin_rows(table: Table, columns: list[dict[str, Any]]) -> None:
    rows = [
        ("stable", "stable", ""),
        ("gain margin", "gain_margin", ""),
        ("phase margin", "phase_margin_deg", "deg"),
        ("gain crossover", "gain_crossover_rad_s", "rad/s"),
        ("phase crossover", "phase_crossover_rad_s", "rad/s"),
        ("delay margin", "delay_margin_s", "s"),
    ]
    for label, key, unit in rows:
        table.add_row(
            f"{label} {f'[{unit}]' if unit else ''}".strip(),
            *(_num(c["margins"].get(key)) for c in columns),
        )


def _columns(result: dict[str, Any]) -> list[dict[str, Any]]:
    return [result["inner"], result] if "inner" in result else [result]


def print_tuning(result: dict[str, Any], saved: Path | None) -> None:
    """A table of one tuning result (inner and outer loop side by side for a cascade)."""
    console = Console()
    columns = _columns(result)
    table = Table(title=f"dnnmrft tune: {result['loop']} ({result['structure']})")
    table.add_column("")
    for c in columns:
        table.add_column(f"{c['loop']} ({c['structure']})", justify="right")
    table.add_row("process", *(_process_text(c["process"]) for c in columns))
    for gain in ("kp", "ki", "kd"):
        table.add_row(gain, *(_num(c["gains"][gain], 6) for c in columns))
    _margin_rows(table, columns)
    table.add_row(
        "ISE (unit " + columns[-1]["reference"] + ")", *(_num(c["cost"]["ise"]) for c in columns)
    )
    table.add_row("ISE increase [%]", *(_num(c["cost"]["ise_increase_pct"], 3) for c in columns))
    console.print(table)
    if "tradeoff" in result:
        curve = result["tradeoff"]
        trade = Table(title="performance-robustness trade-off (tuned loop)")
        for label in ("min gain margin", "gain margin", "phase margin [deg]", "ISE increase [%]"):
            trade.add_column(label, justify="right")
        for row in zip(
            curve["min_gain_margin"],
            curve["gain_margin"],
            curve["phase_margin_deg"],
            curve["ise_increase_pct"],
            strict=True,
        ):
            trade.add_row(*(_num(v) for v in row))
        console.print(trade)
    console.print("gains: u = kp e + ki integral(e) - kd dy/dt, in the log's units")
    if saved is not None:
        console.print(f"saved: {saved}")


def print_margins(result: dict[str, Any]) -> None:
    """A table of predicted margins."""
    console = Console()
    columns = _columns(result)
    table = Table(title=f"dnnmrft margins: {result['loop']}")
    table.add_column("")
    for c in columns:
        table.add_column(c["loop"], justify="right")
    table.add_row("process", *(_process_text(c["process"]) for c in columns))
    for gain in ("kp", "ki", "kd"):
        table.add_row(gain, *(_num(c["gains"][gain], 6) for c in columns))
    _margin_rows(table, columns)
    console.print(table)
