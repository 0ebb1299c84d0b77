"""Bodies of ``dnnmrft report html|rrd``: call the workflow, say where the file is."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from dnnmrft_cli.cli import output

__all__ = ["run_report_html", "run_report_rrd"]


def _run(write: Callable[..., Any], out: str, workspace: str | None, as_json: bool) -> Any:  # noqa: ANN401
    """Write with progress bars; print the JSON, or return the result to be summarised."""
    with output.progress() as steps:
        result = write(workspace, out, steps=steps)
    if as_json:
        print(result.to_json())
    return result


def _notes(result: Any) -> None:  # noqa: ANN401 - an HtmlReport or RrdReport
    for warning in result.warnings:
        output.warning(warning)
    for note in result.notes:
        output.note(note)


def run_report_html(out: str, workspace: str | None, as_json: bool) -> None:
    """``dnnmrft report html``: write the page and say where it is."""
    from dnnmrft_cli.workflows.report import report_html

    result = _run(report_html, out, workspace, as_json)
    if not as_json:
        print(f"report written to {result.path} ({result.bytes / 1e6:.1f} MB, "
              f"{result.figures} figures; sections: {', '.join(result.sections)})")  # fmt: skip
    _notes(result)


def run_report_rrd(out: str, workspace: str | None, as_json: bool) -> None:
    """``dnnmrft report rrd``: write the recording and say where it is."""
    from dnnmrft_cli.workflows.report import report_rrd

    result = _run(report_rrd, out, workspace, as_json)
    if not as_json:
        print(f"recording written to {result.path} ({result.bytes / 1e6:.1f} MB, rerun "
              f"{result.rerun_version}, {len(result.entities)} entities, {result.segments} "
              f"MRFT segments marked; open it with: rerun {result.path})")  # fmt: skip
    _notes(result)
