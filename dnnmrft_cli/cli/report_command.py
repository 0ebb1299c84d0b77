"""``dnnmrft report html|rrd``: the ``report`` group's declarations, then their bodies.

The bodies call the workflow and say where the file is; they import plotly or rerun when
they run (the command line imports this module at start-up).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, QuietOpt, WorkspaceOpt

__all__ = ["report_app", "run_report_html", "run_report_rrd"]

#: The ``report`` group (the command line adds it to its app).
report_app = typer.Typer(
    name="report",
    help="Render the workspace's results: html (one self-contained page) or rrd (a rerun "
    "recording).",
    no_args_is_help=True,
)


@report_app.command("html")
def report_html_command(
    out: Annotated[str, typer.Option("-o", "--out", help="The page to write.")] = "report.html",
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """One self-contained HTML page: logs, loops with Bode/Nyquist and margins, replay."""
    run_report_html(out, workspace, as_json)


@report_app.command("rrd")
def report_rrd_command(
    out: Annotated[str, typer.Option("-o", "--out", help="The recording to write.")] = "flight.rrd",
    workspace: WorkspaceOpt = None,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """A rerun recording: 3-D paths, every loop's channels, MRFT segments, the replay."""
    run_report_rrd(out, workspace, as_json)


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
