"""The evaluation in the model card: one block per domain, written as the models are.

``dnnmrft evaluate --write-card`` puts its figures between the card's evaluation
markers (the other domain's block kept) and refreshes the manifest; the folder is
checked before the evaluation (:func:`check_card_output`) and both files are staged and
renamed into place, the manifest last (:mod:`.model_output`).
"""

from __future__ import annotations

import math
from pathlib import Path

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.training.evaluation import DOMAINS, Evaluation

__all__ = [
    "card_block",
    "check_card_output",
    "format_value",
    "merged_card_section",
    "request_lines",
    "request_notes",
    "verdict_text",
    "write_card_evaluation",
]


def format_value(value: float | None) -> str:
    """A figure for a table: ``n/a`` for none, ``inf`` kept, 4 significant digits."""
    if value is None or math.isnan(value):
        return "n/a"
    return f"{value:.4g}"


def card_block(result: Evaluation, command: str) -> str:
    """The model card's markdown block of one domain's evaluation."""
    lines = [
        f"### {result.domain}",
        "",
        (
            f"`{command}`: {result.read_back} of {result.processes} held-out random processes"
            f" read back (seed {result.seed}); J = inf where a method gave no gains (DNN-MRFT"
            f" {result.dnnmrft.refused}, baseline {result.baseline.refused}) or gains that"
            f" destabilise the true loop (DNN-MRFT {result.dnnmrft.unstable}, baseline"
            f" {result.baseline.unstable}); DNN-MRFT in domain"
            f" {format_value(result.in_domain_fraction)}"
            f" (in-domain samples: J median {format_value(result.dnnmrft_in_domain.j_median)},"
            f" 95th {format_value(result.dnnmrft_in_domain.j_p95)}; baseline on them"
            f" {format_value(result.baseline_in_domain.j_median)},"
            f" {format_value(result.baseline_in_domain.j_p95)});"
            f" identification / baseline wall time {result.median_time_ratio:.3g}"
            " (medians per sample)."
        ),
        "",
        "| figure | DNN-MRFT | baseline | target |",
        "|---|---|---|---|",
    ]
    for check in result.checks():
        target = "" if check.target is None else f"<= {check.target:g}"
        verdict = "" if check.passed is None else (" PASS" if check.passed else " FAIL")
        lines.append(
            f"| {check.figure} | {format_value(check.value)} | {format_value(check.baseline)}"
            f" | {target}{verdict} |"
        )
    if result.requests:
        lines += ["", *request_lines(result)]
    return "\n".join(lines)


def verdict_text(passed: bool | None) -> str:
    """``PASS``, ``FAIL`` or nothing (a figure printed, not judged)."""
    return "" if passed is None else ("PASS" if passed else "FAIL")


def request_notes(result: Evaluation) -> list[str]:
    """One line per request: its tests, how they were tuned, and why any got no gains."""
    notes = []
    for f in result.requests:
        given = f.tests - f.no_gains
        how = "over the model set" if f.robust == given and given else (
            f"over the model set in {f.robust} of {given}" if f.robust else "on the point model"
        )  # fmt: skip
        why = "; ".join(f"{count} x {reason}" for reason, count in f.failures)
        notes.append(
            f"{f.name}: {f.tests} tests, tuned {how}; no gains {f.no_gains}"
            + (f" ({why})" if why else "")
        )
    return notes


def request_lines(result: Evaluation) -> list[str]:
    """The card's table of the requests (the truth: the loop as its controller flies it)."""
    lines = [
        (
            "Requests, each scored on the true loop as the controller it was tuned for flies"
            " it (inner rate, outer rate and derivative form drawn per test):"
        ),
        "",
        *(f"- {note}" for note in request_notes(result)),
        "",
        "| request | figure | DNN-MRFT | target |",
        "|---|---|---|---|",
    ]
    for check in result.request_checks():
        verdict = verdict_text(check.passed)
        target = f"{check.target} {verdict}".strip()
        lines.append(
            f"| {check.request} | {check.figure} | {format_value(check.value)} | {target} |"
        )
    return lines


def merged_card_section(existing: str, block: str, domain: str) -> str:
    """The card's evaluation section with ``block`` in place of ``domain``'s (others kept)."""
    blocks: dict[str, str] = {}
    for part in existing.split("### ")[1:]:
        name = part.split("\n", 1)[0].strip()
        if name in DOMAINS:
            blocks[name] = "### " + part.strip()
    blocks[domain] = block.strip()
    return "\n\n".join(blocks[d] for d in DOMAINS if d in blocks)


def check_card_output(folder: Path) -> None:
    """:class:`SpecError` (exit 2) where the card and manifest of ``folder`` cannot be replaced.

    Asked before an evaluation whose figures go into the card, so that a folder that
    cannot take them is refused before the work.
    """
    from dnnmrft_cli.identification.model_files import MANIFEST
    from dnnmrft_cli.training.model_card import CARD
    from dnnmrft_cli.training.model_output import check_output

    check_output(folder, "models folder", (CARD, MANIFEST), must_exist=True)


def write_card_evaluation(folder: Path, result: Evaluation, command: str) -> None:
    """Put ``result`` in the card of ``folder`` (other domain's block kept), then the manifest.

    The new card and manifest are staged and renamed into place, the manifest last
    (:mod:`.model_output`): an interrupted write leaves both as they were.
    """
    from dnnmrft_cli.errors import ModelFileError
    from dnnmrft_cli.identification.network import read_model_file
    from dnnmrft_cli.training.model_card import (
        CARD,
        EVALUATION_END,
        EVALUATION_START,
        with_evaluation,
    )
    from dnnmrft_cli.training.model_output import install, staged_models

    check_card_output(folder)
    path = folder / CARD
    try:
        card = read_model_file(path).decode("utf-8")
    except UnicodeDecodeError as err:
        msg = f"the model card {path} is not UTF-8 text"
        raise ModelFileError(msg) from err
    if EVALUATION_START not in card or EVALUATION_END not in card:
        msg = f"the model card {path} has no evaluation section"
        raise ModelFileError(msg)
    existing = card.partition(EVALUATION_START)[2].partition(EVALUATION_END)[0]
    section = merged_card_section(existing, card_block(result, command), result.domain)
    try:
        with staged_models(folder) as staging:
            (staging / CARD).write_text(with_evaluation(card, section), encoding="utf-8")
            install(staging, folder)
    except OSError as err:
        msg = f"cannot write the model card {path}: {err.strerror or err}"
        raise SpecError(msg) from err
