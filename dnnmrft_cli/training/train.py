"""``dnnmrft train``: the class tables, the training data and both networks, from scratch.

1. The class tables (:func:`.class_table.build_tables`): inner classes by joint cost,
   the lateral beta and classes per inner class, each class's optimal controllers and
   amplitude scale.
2. Inner data: every inner class and ``inner_offgrid`` random processes of the box,
   each flown ``runs`` times (:mod:`.flights`), labelled with their lowest-cost class.
3. The inner network (:func:`.training.train_classifier`, modified softmax loss).
4. Lateral data per inner class: its lateral classes and random lateral processes seen
   through that inner class's closed loop; the input is the cycle's features and the
   inner class (one-hot), the output every lateral class of every group, the classes of
   other groups weighted at the clip value (never the answer).
5. The lateral network, then the model card and the manifest of sha256 sums.

Everything is seeded: the same command gives the same files on the same machine.
Nothing is written into the models folder before the whole run has succeeded: the files
are staged inside it and renamed into place at the end, the manifest last
(:mod:`.model_output`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.identification.class_costs import COST_CLIP, OUTER_CONSTRAINTS
from dnnmrft_cli.identification.class_table import ClassTable
from dnnmrft_cli.identification.domains import INNER_BOX, LATERAL_BOX
from dnnmrft_cli.identification.features import FEATURE_VERSION, lateral_input
from dnnmrft_cli.identification.model_files import INNER_TABLE, LATERAL_TABLE, MANIFEST
from dnnmrft_cli.identification.network import NETWORK_SCHEMA, write_network
from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.training.class_table_build import class_cascade, write_class_table
from dnnmrft_cli.training.dataset import flight_samples, parallel_costs
from dnnmrft_cli.training.training_run import DomainReport, TrainingPlan, TrainingRun
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS

__all__ = ["FULL", "QUICK", "TrainingPlan", "TrainingRun", "lateral_input", "train_models"]

Array = NDArray[np.float64]
Note = Callable[[str], None]
INNER_CONFIRM = (5, 10)
LATERAL_CONFIRM = (10, 14)


FULL = TrainingPlan(quick=False, inner_offgrid=1500, inner_runs=6, lateral_offgrid=150,
                    lateral_runs=5, epochs=100, hidden=(256, 128))  # fmt: skip
QUICK = TrainingPlan(quick=True, inner_offgrid=24, inner_runs=2, lateral_offgrid=6,
                     lateral_runs=2, epochs=8, hidden=(32,))  # fmt: skip


def _stage(steps: Steps | None, label: str) -> Callable[[int, int], None] | None:
    if steps is None:
        return None

    def report(done: int, total: int) -> None:
        steps(label, done, total)

    return report


def _inner_data(
    table: ClassTable,
    plan: TrainingPlan,
    rng: np.random.Generator,
    note: Note,
    steps: Steps | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.intp], NDArray[np.float32], int, int]:
    beta = float(table.beta or MRFT_BETA)
    processes: list[InnerProcess] = [
        e.process for e in table.classes if isinstance(e.process, InnerProcess)
    ]
    processes += list(INNER_BOX.inner_processes(INNER_BOX.sample(rng, plan.inner_offgrid)))
    gains = [e.gains["pd"] for e in table.classes]
    note(f"inner data: costs of {len(gains)} classes on {len(processes)} processes")
    costs = parallel_costs(processes, gains, beta, INNER_CONSTRAINTS)
    note(f"inner data: flying {len(processes)} processes x {plan.inner_runs} tests")
    x, index = flight_samples(
        processes,
        beta=beta,
        confirm=INNER_CONFIRM,
        runs=plan.inner_runs,
        seed=int(rng.integers(2**31)),
        loop="roll",
        progress=_stage(steps, "inner data: test flights"),
    )
    labels = np.argmin(costs, axis=1)[index]
    lost = len(processes) * plan.inner_runs - x.shape[0]
    return x, labels, costs[index].astype(np.float32), len(processes), lost


def _lateral_data(
    inner: ClassTable,
    lateral: ClassTable,
    plan: TrainingPlan,
    rng: np.random.Generator,
    note: Note,
    steps: Steps | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.intp], NDArray[np.float32], int, int]:
    total = len(lateral.classes)
    inner_count = len(inner.classes)
    xs: list[NDArray[np.float32]] = []
    labels: list[NDArray[np.intp]] = []
    costs: list[NDArray[np.float32]] = []
    flown = lost = 0
    for group in lateral.groups:
        k = int(group.inner_class or 0)
        ids = [c.id for c in group.classes]
        cascades: list[LateralCascade] = [class_cascade(lateral, inner, i) for i in ids]
        closed = cascades[0]
        outers = LATERAL_BOX.lateral_processes(LATERAL_BOX.sample(rng, plan.lateral_offgrid))
        cascades += [LateralCascade(closed.inner, closed.inner_gains, o) for o in outers]
        note(f"lateral data, inner class {k}: {len(cascades)} processes")
        group_costs = parallel_costs(
            cascades, [c.gains["pd"] for c in group.classes], group.beta, OUTER_CONSTRAINTS
        )
        x, index = flight_samples(
            cascades,
            beta=group.beta,
            confirm=LATERAL_CONFIRM,
            runs=plan.lateral_runs,
            seed=int(rng.integers(2**31)),
            loop="y",
            progress=_stage(steps, f"lateral data, inner class {k}: test flights"),
        )
        full = np.full((len(cascades), total), COST_CLIP)
        full[:, ids] = group_costs
        one_hot = np.zeros((x.shape[0], inner_count), dtype=np.float32)
        one_hot[:, k] = 1.0
        xs.append(np.concatenate([x, one_hot], axis=1))
        labels.append(np.asarray(ids)[np.argmin(group_costs, axis=1)][index])
        costs.append(full[index].astype(np.float32))
        flown += len(cascades)
        lost += len(cascades) * plan.lateral_runs - x.shape[0]
    return np.concatenate(xs), np.concatenate(labels), np.concatenate(costs), flown, lost


def _train(
    domain: str,
    data: tuple[NDArray[np.float32], NDArray[np.intp], NDArray[np.float32], int, int],
    classes: int,
    plan: TrainingPlan,
    folder: Path,
    note: Note,
    start: float,
    steps: Steps | None = None,
) -> DomainReport:
    from dnnmrft_cli.training.training import train_classifier

    x, labels, costs, processes, lost = data
    note(f"{domain} network: {x.shape[0]} samples, {classes} classes, {plan.epochs} epochs")

    def epoch(done: int, total: int, loss: float) -> None:
        if steps is not None:
            steps(f"{domain} network: epochs", done, total)
        if done == total or done % max(total // 10, 1) == 0:
            note(f"{domain} network: epoch {done}/{total}, loss {loss:.4f}")

    tensors = train_classifier(
        x, labels, costs, hidden=plan.hidden, epochs=plan.epochs, seed=plan.seed, progress=epoch
    )
    metadata = {
        "schema": NETWORK_SCHEMA,
        "domain": domain,
        "features": str(x.shape[1]),
        "classes": str(classes),
        "feature_version": FEATURE_VERSION,
        "seed": str(plan.seed),
        "torch_threads": "1",
        "samples": str(x.shape[0]),
    }
    network = write_network(folder / f"{domain}.safetensors", tensors, metadata)
    hits = np.argmax(network.logits(x), axis=1) == labels
    accuracy = float(np.mean(hits)) if x.size else math.nan
    return DomainReport(
        domain, classes, processes, int(x.shape[0]), lost, accuracy, time.perf_counter() - start
    )


def _tables(
    folder: Path, staging: Path, quick: bool, domains: tuple[str, ...], say: Note
) -> tuple[ClassTable, ClassTable | None]:
    """The class tables to train on: built anew for ``domains``, else read from ``folder``.

    The tables built are written into ``staging``.
    """
    from dnnmrft_cli.identification.class_table import load_class_table
    from dnnmrft_cli.mrft.kernel import simulate_mrft_compiled as simulator
    from dnnmrft_cli.training.class_table_build import inner_table_for, lateral_table_for

    if "inner" in domains:
        inner_table = inner_table_for(quick, say, simulator)
        write_class_table(inner_table, staging / INNER_TABLE)
    else:
        inner_table = load_class_table(folder / INNER_TABLE, "inner")
    if "lateral" not in domains:
        return inner_table, None
    lateral_table = lateral_table_for(inner_table, quick, say, simulator=simulator)
    write_class_table(lateral_table, staging / LATERAL_TABLE)
    return inner_table, lateral_table


def _written_names(domains: tuple[str, ...]) -> tuple[str, ...]:
    """The files a run of ``domains`` replaces (the manifest besides)."""
    from dnnmrft_cli.training.model_card import CARD

    names: list[str] = []
    if "inner" in domains:
        names += [INNER_TABLE, "inner.safetensors"]
    if "lateral" in domains:
        names += [LATERAL_TABLE, "lateral.safetensors"]
    if "inner" in domains and "lateral" in domains:
        names.append(CARD)
    return (*names, MANIFEST)


def train_models(
    folder: Path,
    plan: TrainingPlan = FULL,
    note: Note | None = None,
    domains: tuple[str, ...] = ("inner", "lateral"),
    steps: Steps | None = None,
) -> TrainingRun:
    """Regenerate the class tables, the networks of ``domains`` and the manifest in ``folder``.

    ``note`` receives a line per stage, ``steps`` the progress within a stage (the
    command line draws bars from it).

    ``("lateral",)`` alone trains on the inner class table already in ``folder``;
    ``("inner",)`` alone leaves the lateral files as they are (their groups belong to
    the previous inner classes: train the lateral domain again after it).

    Before any work, ``folder`` must be one the files can go to and torch importable
    (:class:`SpecError`, exit 2, otherwise). Every file is written into a staging folder
    and renamed into ``folder`` only once the whole run has succeeded, the manifest last
    (:mod:`.model_output`): a failed or interrupted run leaves ``folder`` as it was.
    """
    from dnnmrft_cli.training.model_output import check_output, install, staged_models
    from dnnmrft_cli.training.training import require_torch

    unknown = sorted(set(domains) - {"inner", "lateral"})
    if unknown or not domains:
        msg = f"training covers the inner and lateral domains, not {unknown or 'none'}"
        raise SpecError(msg)
    check_output(folder, "models folder", _written_names(domains))
    if "inner" not in domains:  # the lateral domain trains on the inner table there
        from dnnmrft_cli.identification.class_table import load_class_table

        load_class_table(folder / INNER_TABLE, "inner")
    require_torch()
    say = note or (lambda _text: None)
    try:
        with staged_models(folder) as staging:
            run = _train_into(folder, staging, plan, say, domains, steps)
            install(staging, folder)
    except OSError as err:
        msg = f"cannot write the models in {folder}: {err.strerror or err}"
        raise SpecError(msg) from err
    return run


def _train_into(
    folder: Path,
    staging: Path,
    plan: TrainingPlan,
    say: Note,
    domains: tuple[str, ...],
    steps: Steps | None,
) -> TrainingRun:
    """The run of :func:`train_models`, its files written into ``staging``."""
    begin = time.perf_counter()
    inner_table, lateral_table = _tables(folder, staging, plan.quick, domains, say)
    tables_seconds = time.perf_counter() - begin
    rng = np.random.default_rng(plan.seed)
    inner = lateral = None
    if "inner" in domains:
        start = time.perf_counter()
        inner = _train(
            "inner", _inner_data(inner_table, plan, rng, say, steps), len(inner_table.classes),
            plan, staging, say, start, steps,
        )  # fmt: skip
    if lateral_table is not None:
        start = time.perf_counter()
        lateral = _train(
            "lateral", _lateral_data(inner_table, lateral_table, plan, rng, say, steps),
            len(lateral_table.classes), plan, staging, say, start, steps,
        )  # fmt: skip
    run = TrainingRun(
        str(folder), plan, tables_seconds, inner, lateral, time.perf_counter() - begin
    )
    if inner is not None and lateral is not None and lateral_table is not None:
        from dnnmrft_cli.training.model_card import write_card

        write_card(staging, run, inner_table, lateral_table)
    return run
