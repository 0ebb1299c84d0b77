"""Body of ``dnnmrft inspect``: read the log, find the MRFT segments, render.

Kept apart from the tuning commands so that ``inspect`` imports no optimiser.
"""

from __future__ import annotations

import json

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.render_inspection import print_inspection
from dnnmrft_cli.serialise import jsonable

__all__ = ["run_inspect"]


def run_inspect(
    log: str, profile: str | None, options: dict[str, str], details: bool, as_json: bool
) -> None:
    """``dnnmrft inspect``: print the report; a log without MRFT segments is a finding."""
    from dnnmrft_cli.logs.base import MissingDefinitionError
    from dnnmrft_cli.mrft.inspection import MIN_STEADY_CYCLES, inspect_log

    try:
        with output.progress() as steps:
            report = inspect_log(log, profile, steps=steps, **options)
    except MissingDefinitionError as err:
        msg = f"{err} (--msg-dir FOLDER)"
        raise MissingDefinitionError(msg) from err
    if as_json:
        print(json.dumps(jsonable(report.to_dict(details)), indent=2, allow_nan=False))
    else:
        print_inspection(report)
    for note in report.notes:
        output.note(note)
    if not report.segments:
        loops = ", ".join(report.loops_checked) or "none: no command channel found"
        output.note(f"no MRFT segment in {log} (loops checked: {loops})")
    elif not report.usable_segments:
        short = ", ".join(
            f"{s.loop} {s.t_start:.1f}-{s.t_end:.1f} s has {s.n_cycles}" for s in report.segments
        )
        output.note(f"no MRFT segment has {MIN_STEADY_CYCLES} steady cycles ({short})")
