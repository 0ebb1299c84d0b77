"""The ``dnnmrft inspect`` report as tables: the log's channels and its MRFT segments."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

from dnnmrft_cli.cli.output import markup
from dnnmrft_cli.loops import LOOP_CHANNELS, LOOPS

if TYPE_CHECKING:
    from dnnmrft_cli.logs.base import Channel
    from dnnmrft_cli.mrft.inspection import Inspection
    from dnnmrft_cli.mrft.segments import MrftSegment

__all__ = ["print_inspection", "source_text"]

#: Unit of each canonical output channel (the profiles convert to SI).
_OUTPUT_UNITS = {loop.output: loop.output_unit for loop in LOOPS}


def _num(value: float | None, digits: int = 4) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}g}"


def source_text(channel: Channel) -> str:
    """Where the channel comes from, with its sign and unit conversion (``-NKF1:PD``)."""
    return channel.origin.label() if channel.origin is not None else channel.source


def _channels_table(report: Inspection) -> Table:
    table = Table(title="channels")
    table.add_column("channel", no_wrap=True)
    table.add_column("source (sign, unit conversion)", overflow="fold")
    table.add_column(markup("median rate [Hz]"), justify="right", no_wrap=True)
    table.add_column(markup("samples/span [s]"), justify="right", no_wrap=True)
    for c in report.channels:
        table.add_row(
            markup(c.name),
            markup(source_text(c)),
            _num(c.median_rate_hz),
            f"{c.samples} / {c.duration_s:.1f}",
        )
    return table


def _segments_table(report: Inspection) -> Table:
    """One column per segment, one row per quantity with its unit."""
    table = Table(title="MRFT segments")
    table.add_column("", no_wrap=True)
    for s in report.segments:
        table.add_column(markup(s.loop or "?"), justify="right", overflow="fold")
    segments = report.segments
    rows = [
        ("start [s]", [f"{s.t_start:.2f}" for s in segments]),
        ("end [s]", [f"{s.t_end:.2f}" for s in segments]),
        ("h [command units]", [_num(s.h) for s in segments]),
        ("bias [command units]", [_num(s.bias) for s in segments]),
        ("beta [-]", [_num(s.beta, 3) for s in segments]),
        ("steady cycles [count]", [str(s.n_cycles) for s in segments]),
        ("period [s]", [_num(s.period_s) for s in segments]),
        ("amplitude [output unit]", [_amplitude(s) for s in segments]),
        ("flags", [_flags(s) for s in segments]),
    ]
    for label, cells in rows:
        table.add_row(markup(label), *(markup(cell) for cell in cells))
    return table


def _amplitude(segment: MrftSegment) -> str:
    """The amplitude with the unit of the loop's output (``0.0265 rad``)."""
    text = _num(segment.amplitude)
    unit = _OUTPUT_UNITS.get(LOOP_CHANNELS.get(segment.loop, ("", ""))[0], "")
    return f"{text} {unit}" if unit and text != "-" else text


def _flags(segment: MrftSegment) -> str:
    raised = [name for name, value in segment.quality.to_dict().items() if value is True]
    if segment.output_inverted:
        raised.append("output_inverted")
    return ", ".join(raised) or "-"


def print_inspection(report: Inspection) -> None:
    """Channels and MRFT segments of a log; ``MRFT segments: none`` when it has none."""
    console = Console()
    profile = f"profile {report.profile}"
    if report.profile_picked:
        profile += f" ({report.profile_reason})"
    console.print(
        markup(
            f"{report.path}: {report.format}, {report.duration_s:.1f} s, "
            f"{len(report.topics)} topics/columns, {profile}"
        )
    )
    console.print(_channels_table(report))
    console.print(
        "median rate: 1 / the median time step (the logging rate where samples "
        "have gaps); samples/span: the count over the time from the first to the last"
    )
    if report.missing:
        console.print(markup(f"not in this log: {', '.join(report.missing)}"))
    if not report.segments:
        console.print("MRFT segments: none")
        return
    console.print(_segments_table(report))
