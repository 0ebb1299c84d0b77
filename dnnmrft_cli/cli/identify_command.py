"""Bodies of ``dnnmrft identify`` and ``dnnmrft train``: parse, call, render."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.table import Table

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.render_tuning import number
from dnnmrft_cli.identification.dataset import COST_CLIP
from dnnmrft_cli.identification.identify import LoopIdentification
from dnnmrft_cli.identification.identify_log import Identification
from dnnmrft_cli.identification.training_run import TrainingRun

_UNITS = {"T_prop": " [s]", "T1": " [s]", "T2": " [s]", "tau": " [s]"}

__all__ = ["print_training", "run_identify", "run_train"]


def run_identify(
    log: str,
    loop: str,
    profile: str | None,
    models: str | None,
    workspace: str | None,
    as_json: bool,
) -> None:
    """``dnnmrft identify``: identify every MRFT segment, store, render."""
    from dnnmrft_cli.workflows.identify import identify
    from dnnmrft_cli.workspace import Workspace

    space = Workspace.resolve(workspace)
    loops = [part.strip() for part in loop.split(",") if part.strip()] or ["all"]
    with output.progress() as steps:
        result = identify(
            log, loops=loops, profile=profile, workspace=space, models=models, steps=steps
        )
    if as_json:
        print(result.to_json())
    else:
        _print_identification(result, space.root)
    for entry in result.loops:
        for warning in entry.warnings:
            output.warning(f"{entry.loop}: {warning}")
    for note in result.notes:
        output.note(note)


def _alternatives(entry: LoopIdentification) -> str:
    def cost(value: float) -> str:
        return "unstable" if value >= COST_CLIP else f"J {value:.3g}"

    return ", ".join(
        f"{a.class_id} ({a.probability:.2f}, {cost(a.joint_cost)})" for a in entry.alternatives[1:]
    )


def _rows(entry: LoopIdentification) -> dict[str, str]:
    values = entry.process.to_dict()
    process = {k: values.get(k) for k in ("K", "T_prop", "T1", "T2", "tau")}
    gains, margins = entry.tuning.gains, entry.tuning.margins
    via = f"{entry.inner_loop} ({entry.inner_source})" if entry.inner_loop else "-"
    return {
        "class (p)": f"{entry.class_id} ({entry.confidence:.2f})",
        "next classes": _alternatives(entry) or "-",
        **{f"{k}{_UNITS.get(k, '')}": number(v) for k, v in process.items()},
        "refined (fit error)": f"{'yes' if entry.refined else 'no'} ({entry.fit_error:.3f})",
        "inner loop": via,
        "structure": entry.tuning.structure,
        "kp": number(gains.kp),
        "ki": number(gains.ki),
        "kd": number(gains.kd),
        "gain margin": number(margins.gain_margin, 3),
        "phase margin [deg]": number(margins.phase_margin_deg, 3),
        "beta flown (expected)": f"{number(entry.mrft.beta, 3)} ({number(entry.expected_beta, 3)})",
        "in domain": "yes" if entry.in_domain else "NO",
    }


def _print_identification(result: Identification, root: Path) -> None:
    """One column per identified loop; the rows every loop has."""
    console = Console()
    table = Table(title=escape(f"dnnmrft identify: {result.log.path}"))
    table.add_column("")
    columns = [_rows(entry) for entry in result.loops]
    for entry in result.loops:
        table.add_column(escape(entry.loop), justify="right")
    labels = list(dict.fromkeys(label for column in columns for label in column))
    for label in labels:
        table.add_row(escape(label), *(escape(c.get(label, "-")) for c in columns))
    console.print(table)
    console.print(
        escape(
            f"gains in log units (u = kp e + ki integral(e) - kd dy/dt); saved:"
            f" {root}/identification/<loop>.json"
        )
    )


def run_train(loop: str, quick: bool, folder_option: str | None, seed: int, as_json: bool) -> None:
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
    folder = Path(folder_option) if folder_option else models_folder()
    with output.progress() as steps:
        run = train_models(
            folder, plan, note=output.note, domains=domains[loop],
            steps=steps,
        )  # fmt: skip
    if as_json:
        print(run.to_json())
    else:
        print_training(run)


def print_training(run: TrainingRun) -> None:
    """A line per domain trained, then where the models went."""
    for report in (run.inner, run.lateral):
        if report is not None:
            print(
                f"{report.domain}: {report.classes} classes, {report.samples} samples of "
                f"{report.processes} processes ({report.lost} lost), train accuracy "
                f"{report.train_accuracy:.3f}, {report.seconds:.0f} s"
            )
    print(f"models written to {run.folder} in {run.seconds:.0f} s (class tables "
          f"{run.tables_seconds:.0f} s)")  # fmt: skip
