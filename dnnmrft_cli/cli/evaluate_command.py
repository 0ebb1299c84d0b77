"""``dnnmrft evaluate``: its declaration, then its body (DNN-MRFT against the baseline).

The body imports the evaluation when it runs (the command line imports this module at
start-up).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from dnnmrft_cli.cli import output
from dnnmrft_cli.cli.flags import JsonOpt, ModelsOpt, QuietOpt
from dnnmrft_cli.errors import SpecError

__all__ = ["evaluate_command", "run_evaluate"]

LOOPS = ("inner", "lateral")
#: The largest ``--time-budget`` [min]: a week.
MAX_BUDGET_MINUTES = 7 * 24 * 60


def evaluate_command(
    loop: Annotated[str, typer.Option(help="Domain: inner (as roll) or lateral (as y).")] = "inner",
    processes: Annotated[int, typer.Option(help="Held-out random processes (1 to 5000).")] = 1000,
    seed: Annotated[int, typer.Option(help="Seed of the samples (training uses 0).")] = 9,
    models: ModelsOpt = None,
    workers: Annotated[int, typer.Option(help="Worker processes.")] = 2,
    as_json: JsonOpt = False,
    quiet: QuietOpt = False,  # noqa: ARG001 - its callback sets it
    write_card: Annotated[
        bool,
        typer.Option(help="Put the figures in the models' card.md and refresh the manifest."),
    ] = False,
    time_budget: Annotated[
        float,
        typer.Option(
            help="Minutes the run may take: a run estimated to take longer is refused "
            f"(at most {MAX_BUDGET_MINUTES})."
        ),
    ] = 60.0,
) -> None:
    """DNN-MRFT identification against the MRFT + describing-function baseline."""
    run_evaluate(loop, processes, seed, models, workers, as_json, write_card, time_budget)


def run_evaluate(
    loop: str,
    processes: int,
    seed: int,
    models: str | None,
    workers: int,
    as_json: bool,
    write_card: bool,
    time_budget: float = 60.0,
) -> None:
    """``dnnmrft evaluate``: evaluate, render, and optionally write the model card.

    Every option, the run's estimated time against ``time_budget`` [min] and, with
    ``write_card``, the models folder are checked before any work.
    """
    from dnnmrft_cli.errors import ResourceLimitError
    from dnnmrft_cli.identification.model_files import models_folder
    from dnnmrft_cli.training.evaluation import MAX_PROCESSES, MAX_SEED
    from dnnmrft_cli.training.evaluation_card import check_card_output
    from dnnmrft_cli.training.evaluation_run import (
        SECONDS_PER_SAMPLE,
        check_request,
        estimated_seconds,
        evaluate,
        format_duration,
    )

    if loop not in LOOPS:
        msg = f"--loop takes inner or lateral, not '{loop}'"
        raise SpecError(msg)
    if not 1 <= processes <= MAX_PROCESSES:
        msg = f"--processes takes 1 to {MAX_PROCESSES}, got {processes}"
        raise SpecError(msg)
    if not 0 <= seed <= MAX_SEED:
        msg = f"--seed takes 0 to {MAX_SEED} (2^32 - 1), got {seed}"
        raise SpecError(msg)
    if not 0 < time_budget <= MAX_BUDGET_MINUTES:  # NaN too
        msg = f"--time-budget takes minutes in (0, {MAX_BUDGET_MINUTES}], got {time_budget:g}"
        raise SpecError(msg)
    check_request(loop, processes, seed, workers)
    estimate = estimated_seconds(loop, processes, workers)
    if estimate > time_budget * 60:
        msg = (
            f"this evaluation would take about {format_duration(estimate)} here ({processes}"
            f" {loop} processes at {SECONDS_PER_SAMPLE[loop]:g} s each on {workers} worker"
            f"{'s' if workers > 1 else ''}, measured), more than --time-budget"
            f" {time_budget:g} min: give fewer --processes, more --workers or a larger"
            " --time-budget"
        )
        raise ResourceLimitError(msg)
    folder = Path(models) if models else None
    if write_card:
        check_card_output(folder or models_folder())

    with output.progress() as steps:
        result = evaluate(
            loop, processes, seed, folder, workers,
            progress=(lambda done, total: steps(f"evaluating {loop}", done, total))
            if steps is not None else None,
        )  # fmt: skip
    if as_json:
        print(result.to_json())
    else:
        _print_evaluation(result)
    if write_card:
        from dnnmrft_cli.training.evaluation_card import write_card_evaluation

        target = folder or models_folder()
        command = f"dnnmrft evaluate --loop {loop} --processes {processes} --seed {seed}"
        write_card_evaluation(target, result, command)
        output.note(f"the evaluation is in {target / 'card.md'}")


def _print_evaluation(result: object) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    from dnnmrft_cli.training.evaluation import Evaluation
    from dnnmrft_cli.training.evaluation_card import format_value, request_notes, verdict_text

    if not isinstance(result, Evaluation):
        return
    console = Console()
    table = Table(
        title=escape(
            f"dnnmrft evaluate: {result.domain} loop, {result.read_back} of "
            f"{result.processes} held-out processes read back (seed {result.seed})"
        )
    )
    for column in ("figure", "DNN-MRFT", "baseline", "target", "result", "beats baseline"):
        table.add_column(escape(column), justify="left" if column == "figure" else "right")
    for check in result.checks():
        table.add_row(
            escape(check.figure),
            format_value(check.value),
            format_value(check.baseline),
            "" if check.target is None else f"<= {check.target:g}",
            "" if check.passed is None else ("PASS" if check.passed else "FAIL"),
            "" if check.beats_baseline is None else ("yes" if check.beats_baseline else "no"),
        )
    console.print(table)
    console.print(
        escape(
            f"J = inf: no gains (DNN-MRFT {result.dnnmrft.refused}, baseline "
            f"{result.baseline.refused}), unstable (DNN-MRFT {result.dnnmrft.unstable}, "
            f"baseline {result.baseline.unstable}); DNN-MRFT in domain "
            f"{format_value(result.in_domain_fraction)} (J median there "
            f"{format_value(result.dnnmrft_in_domain.j_median)}, 95th "
            f"{format_value(result.dnnmrft_in_domain.j_p95)}); wall time identification / "
            f"baseline {result.median_time_ratio:.3g} (medians per sample); models "
            f"{result.models}; {result.seconds:.0f} s"
        )
    )
    if not result.requests:
        return
    requests = Table(title="requests, on the true loop as the controller it was tuned for flies it")
    for column in ("request", "figure", "DNN-MRFT", "target", "result"):
        requests.add_column(column, justify="left" if column in ("request", "figure") else "right")
    for row in result.request_checks():
        requests.add_row(
            escape(row.request), escape(row.figure), format_value(row.value),
            escape(row.target), verdict_text(row.passed),
        )  # fmt: skip
    console.print(requests)
    for note in request_notes(result):
        console.print(escape(note))
