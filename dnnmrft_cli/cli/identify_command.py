"""Bodies of ``dnnmrft identify`` and ``dnnmrft train``: parse, call, render."""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from dnnmrft_cli.cli.render_tuning import number, process_text

__all__ = ["run_identify", "run_train"]


def run_identify(
    log: str,
    loop: str,
    profile: str | None,
    models: str | None,
    workspace: str | None,
    as_json: bool,
) -> None:
    """``dnnmrft identify``: identify every MRFT segment, store, render."""
    from dnnmrft_cli.identification.identify_log import identify
    from dnnmrft_cli.workspace import Workspace

    space = Workspace.resolve(workspace)
    loops = [part.strip() for part in loop.split(",") if part.strip()] or ["all"]
    result = identify(log, loops=loops, profile=profile, workspace=space, models=models)
    if as_json:
        print(result.to_json())
    else:
        _print_identification(result, space.root)
    for entry in result.loops:
        for warning in entry.warnings:
            print(f"warning: {entry.loop}: {warning}", file=sys.stderr)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)


def _print_identification(result: object, root: Path) -> None:
    from dnnmrft_cli.identification.identify_log import Identification

    if not isinstance(result, Identification):
        return
    console = Console()
    table = Table(title=escape(f"dnnmrft identify: {result.log.path}"))
    for column in ("loop", "class (p)", "process", "gains", "GM", "PM [deg]", "in domain"):
        table.add_column(escape(column))
    for entry in result.loops:
        gains = entry.tuning.gains
        margins = entry.tuning.margins
        alternatives = ", ".join(
            f"{a.class_id} ({a.probability:.2f}, J {a.joint_cost:.3g})" for a in entry.alternatives
        )
        via = f" via {entry.inner_loop} ({entry.inner_source})" if entry.inner_loop else ""
        table.add_row(
            escape(entry.loop + via),
            escape(alternatives),
            escape(process_text(entry.process) + (" (refined)" if entry.refined else "")),
            escape(f"kp={number(gains.kp)} ki={number(gains.ki)} kd={number(gains.kd)}"),
            number(margins.gain_margin, 3),
            number(margins.phase_margin_deg, 3),
            "yes" if entry.in_domain else "NO",
        )
    console.print(table)
    console.print(escape(f"saved: {root}/identification/<loop>.json"))


def run_train(loop: str, quick: bool, output: str | None, seed: int) -> None:
    """``dnnmrft train``: regenerate class tables, data and networks (prints progress)."""
    from dataclasses import replace

    from dnnmrft_cli.errors import SpecError
    from dnnmrft_cli.identification.model_files import models_folder
    from dnnmrft_cli.identification.train import FULL, QUICK, train_models

    domains = {"all": ("inner", "lateral"), "inner": ("inner",), "lateral": ("lateral",)}
    if loop not in domains:
        msg = f"training covers the inner and lateral domains: all, inner or lateral, not '{loop}'"
        raise SpecError(msg)
    if not 0 <= seed < 2**31:
        msg = f"the seed must be in [0, 2^31), got {seed}"
        raise SpecError(msg)
    plan = replace(QUICK if quick else FULL, seed=seed)
    folder = Path(output) if output else models_folder()
    console = Console(stderr=True)
    run = train_models(
        folder, plan, note=lambda text: console.print(escape(text)), domains=domains[loop]
    )
    print(run.to_json())
