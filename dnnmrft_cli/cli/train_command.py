"""``dnnmrft train``: its declaration, then its body (regenerate the models, print progress).

The body imports the training pipeline when it runs (the command line imports this module
at start-up).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, QuietOpt

if TYPE_CHECKING:
    from dnnmrft_cli.training.training_run import TrainingRun

__all__ = ["print_training", "run_train", "train_command"]


def train_command(
    loop: Annotated[
        str,
        typer.Option(help="Domain to train: all, inner (SOIPTD) or lateral (x/y)."),
    ] = "all",
    quick: Annotated[
        bool, typer.Option(help="Coarse classes and little data: a check in about a minute.")
    ] = False,
    folder: Annotated[
        str | None,
        typer.Option(
            "--output",
            help="Folder to write the models to (default: the package's models/).",
            show_default=False,
        ),
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the data and the training.")] = 0,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
) -> None:
    """Regenerate the class tables, training data and networks from scratch (CPU; needs torch)."""
    run_train(loop, quick, folder, seed, as_json)


def run_train(loop: str, quick: bool, folder_option: str | None, seed: int, as_json: bool) -> None:
    """``dnnmrft train``: regenerate class tables, data and networks (prints progress)."""
    from dataclasses import replace

    from dnnmrft_cli.errors import SpecError
    from dnnmrft_cli.identification.model_files import models_folder
    from dnnmrft_cli.training.train import FULL, QUICK, train_models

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
