"""The model card: what the shipped networks are, how they were made, how well they do.

``card.md`` beside the weights is written by ``dnnmrft train`` (domain, data, command,
seed, sizes, times) and completed by ``dnnmrft evaluate`` (its figures, between the
``EVALUATION`` markers); the manifest then lists its sha256 like every other file.
"""

from __future__ import annotations

import platform
from pathlib import Path
from typing import TYPE_CHECKING

from dnnmrft_cli.staging import write_text_atomic

if TYPE_CHECKING:
    from dnnmrft_cli.identification.class_table import ClassTable
    from dnnmrft_cli.training.training_run import TrainingRun

__all__ = [
    "CARD",
    "EVALUATION_END",
    "EVALUATION_START",
    "replace_evaluation",
    "with_evaluation",
    "write_card",
]

CARD = "card.md"
EVALUATION_START = "<!-- EVALUATION -->"
EVALUATION_END = "<!-- /EVALUATION -->"


def _machine() -> str:
    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text(encoding="utf-8").splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return name


def write_card(folder: Path, run: TrainingRun, inner: ClassTable, lateral: ClassTable) -> None:
    """Write ``card.md`` for a training run (the evaluation section left to evaluate)."""
    plan = run.plan
    if run.inner is None or run.lateral is None:
        return
    command = "dnnmrft train --quick" if plan.quick else "dnnmrft train"
    betas = sorted({round(g.beta, 4) for g in lateral.groups})
    lines = [
        "# dnnmrft models: DNN-MRFT class tables and networks",
        "",
        (f"Made by `{command}` (seed {plan.seed}) in {run.seconds:.0f} s on {_machine()}"
        f" ({run.tables_seconds:.0f} s class tables, {run.inner.seconds:.0f} s inner data and"
        f" network, {run.lateral.seconds:.0f} s lateral)."),
        "",
        "## Domains",
        "",
        ("* inner (roll, pitch, altitude; yaw where its cycle is in domain): SOIPTD"
        " `K e^(-tau s) / (s (T_prop s + 1)(T1 s + 1))`, T_prop [0.015, 0.3] s,"
        " T1 [0.2, 2] s, tau [0.0005, 0.03] s; MRFT beta"
        f" {inner.beta:g}; {len(inner.classes)} classes at J* = {inner.j_star:g}."),
        ("* lateral (x, y) through the closed inner loop: `K e^(-tau s) / (s (T2 s + 1))`,"
        " T2 [0.2, 6] s, tau [0.0005, 0.15] s; per inner class"
        f" {', '.join(str(len(g.classes)) for g in lateral.groups)} classes"
        f" ({len(lateral.classes)} in all), lateral betas {', '.join(f'{b:g}' for b in betas)}."),
        "",
        "## Data",
        "",
        (f"* inner: the classes and {plan.inner_offgrid} random processes (log-uniform over"
        f" the box), {plan.inner_runs} simulated MRFT tests each: {run.inner.samples} samples"
        f" ({run.inner.lost} tests not read back)."),
        (f"* lateral: per inner class its classes and {plan.lateral_offgrid} random processes,"
        f" {plan.lateral_runs} tests each: {run.lateral.samples} samples ({run.lateral.lost}"
        " not read back)."),
        ("* each test: controller 240 Hz to 1 kHz, log 120 Hz to 1 kHz, hold 20 ms,"
        " confirmation 5 or 10 samples (inner), 10 or 14 (lateral), relay bias up to"
        " +-0.5 h, zero-mean noise up to 10 % of the amplitude (up to 0.2 % seen by the"
        " law); labels: the lowest-cost class."),
        "",
        "## Networks",
        "",
        (f"* MLP {' -> '.join(map(str, plan.hidden))} (ReLU, batch norm folded, dropout in"
        f" training), {plan.epochs} epochs, modified softmax loss with J-weighted logits."),
        (f"* training accuracy: inner {run.inner.train_accuracy:.3f}, lateral"
        f" {run.lateral.train_accuracy:.3f} (exact class on the training samples)."),
        "",
        "## Evaluation",
        "",
        EVALUATION_START,
        "Not evaluated yet: `dnnmrft evaluate` writes its figures here.",
        EVALUATION_END,
        "",
    ]
    write_text_atomic(folder / CARD, "\n".join(lines))


def with_evaluation(card: str, text: str) -> str:
    """The card ``card`` with ``text`` between its evaluation markers."""
    head, _, rest = card.partition(EVALUATION_START)
    _, _, tail = rest.partition(EVALUATION_END)
    return f"{head}{EVALUATION_START}\n{text.strip()}\n{EVALUATION_END}{tail}"


def replace_evaluation(folder: Path, text: str) -> None:
    """Put ``text`` between the card's evaluation markers."""
    card = (folder / CARD).read_text(encoding="utf-8")
    write_text_atomic(folder / CARD, with_evaluation(card, text))
