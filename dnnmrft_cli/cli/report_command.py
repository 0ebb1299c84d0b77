"""Bodies of ``dnnmrft report html|rrd``: call the library, say where the file is."""

from __future__ import annotations

from dnnmrft_cli.cli import output

__all__ = ["run_report_html", "run_report_rrd"]


def run_report_html(out: str, workspace: str | None, as_json: bool) -> None:
    """``dnnmrft report html``: write the page and say where it is."""
    from dnnmrft_cli.report.html import report_html

    with output.progress() as steps:
        result = report_html(workspace, out, steps=steps)
    if as_json:
        print(result.to_json())
    else:
        size = result.bytes / 1e6
        print(f"report written to {result.path} ({size:.1f} MB, {result.figures} figures; "
              f"sections: {', '.join(result.sections)})")  # fmt: skip
    for note in result.notes:
        output.note(note)


def run_report_rrd(out: str, workspace: str | None, as_json: bool) -> None:
    """``dnnmrft report rrd``: write the recording and say where it is."""
    from dnnmrft_cli.report.rrd import report_rrd

    with output.progress() as steps:
        result = report_rrd(workspace, out, steps=steps)
    if as_json:
        print(result.to_json())
    else:
        size = result.bytes / 1e6
        print(f"recording written to {result.path} ({size:.1f} MB, rerun {result.rerun_version}, "
              f"{len(result.entities)} entities, {result.segments} MRFT segments marked; "
              f"open it with: rerun {result.path})")  # fmt: skip
    for note in result.notes:
        output.note(note)
