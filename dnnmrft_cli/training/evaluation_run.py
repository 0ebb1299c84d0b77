"""Running ``dnnmrft evaluate``: every bound checked, the time estimated, the samples run.

:func:`check_request` refuses, before any work, a request outside its bounds or whose
:func:`estimated_seconds` exceed the time budget; :func:`evaluate` then draws the
samples, runs them over a pool of worker processes (each loads the models once) and
gathers the figures (:mod:`.evaluation`).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from dnnmrft_cli.errors import ResourceLimitError, SpecError
from dnnmrft_cli.identification.class_table import ClassTable
from dnnmrft_cli.identification.domains import DomainName
from dnnmrft_cli.plant.digital import CONTINUOUS
from dnnmrft_cli.training.evaluation import (
    DOMAINS,
    EVALUATION_SEED,
    MAX_PROCESSES,
    MAX_SEED,
    NORMALISING_BETA,
    TARGETS,
    Evaluation,
    Sample,
    figures,
    figures_of_requests,
    order_statistic,
)
from dnnmrft_cli.training.evaluation_lateral import lateral_sample
from dnnmrft_cli.training.evaluation_samples import (
    Floor,
    Identified,
    Identifier,
    SampleSpec,
    draw_samples,
    inner_sample,
    without_noise,
)
from dnnmrft_cli.tuning.results import INNER_PM_FLOOR_DEG, LATERAL_PM_FLOOR_DEG

if TYPE_CHECKING:
    from dnnmrft_cli.identification.identify import IdentificationModels
    from dnnmrft_cli.mrft.segments import MrftSegment

__all__ = [
    "SECONDS_PER_SAMPLE",
    "START_SECONDS",
    "check_request",
    "estimated_seconds",
    "evaluate",
    "evaluate_sample",
    "format_duration",
]

Progress = Callable[[int, int], None]
#: CPU seconds one sample takes a worker (fly, read back, identify, baseline, tune each
#: request for the sample's controller, score on the truth), with the shipped models on
#: the 2-core AMD EPYC at a load of about 1: ``/usr/bin/time python -m dnnmrft_cli
#: evaluate --loop inner --processes 20 --workers 1 --json`` took 55.6 s user+sys,
#: ``--processes 1`` 5.1 s (the start, 2.5 s, and one sample), ``--loop lateral
#: --processes 8`` 102.2 s: (55.6 - 5.1) / 19 = 2.7 s inner, (102.2 - 2.5) / 8 = 12.5 s
#: lateral. Most of a lateral sample is its two ``tune --loop y`` over the model sets
#: (about 4 s each) and its two identifications. docs/identification.md.
SECONDS_PER_SAMPLE: dict[str, float] = {"inner": 2.7, "lateral": 12.5}
#: Seconds of a run whatever its size (imports, the models read, each worker's start).
START_SECONDS = 5.0

#: Models loaded in this process, by folder (each worker loads its own once).
_LOADED: dict[str, IdentificationModels] = {}


def evaluate_sample(
    spec: SampleSpec,
    identifier: Identifier,
    tables: tuple[ClassTable, ClassTable],
    floor: Floor | None = None,
) -> Sample:
    """One sample (module docstring) with ``identifier`` and the (inner, lateral) tables.

    ``floor`` given, an inner sample's ``--nominal`` request gets the test's own
    ``|dGM|/GM`` floor for its gains (:data:`Floor`).
    """
    with np.errstate(over="ignore", divide="ignore", invalid="ignore", under="ignore"):
        if spec.outer is None or spec.outer_conditions is None:
            sample = inner_sample(spec, identifier, tables[0], floor)
            return replace(
                sample, log_hz=spec.inner_conditions.log_hz,
                inner_hz=spec.inner_controller.rate_hz or math.nan,
                derivative=spec.inner_controller.derivative,
            )  # fmt: skip
        sample = lateral_sample(spec, identifier, tables[1])
        outer = spec.outer_controller or CONTINUOUS
        return replace(
            sample, log_hz=spec.outer_conditions.log_hz,
            inner_hz=spec.inner_controller.rate_hz or math.nan,
            outer_hz=outer.rate_hz or math.nan, derivative=outer.derivative,
        )  # fmt: skip


def _models(folder: str | None) -> IdentificationModels:
    from dnnmrft_cli.identification.identify import IdentificationModels

    key = folder or ""
    if key not in _LOADED:
        _LOADED[key] = IdentificationModels.load(None if folder is None else Path(folder))
    return _LOADED[key]


def _identifier(models: IdentificationModels) -> Identifier:
    from dnnmrft_cli.identification.identify import LoopIdentification, identify_segment

    def identify(
        segment: MrftSegment, loop: str, inner: Identified | None, log_hz: float, test_hz: float
    ) -> Identified:
        known = cast("LoopIdentification | None", inner)
        return identify_segment(
            segment, models, loop=loop, inner=known, log_rate_hz=log_hz, test_rate_hz=test_hz
        )

    return identify


def _job(job: tuple[SampleSpec, str | None, Floor | None]) -> Sample:
    spec, folder, floor = job
    models = _models(folder)
    tables = (models.inner_table, models.lateral_table)
    return evaluate_sample(spec, _identifier(models), tables, floor)


def estimated_seconds(domain: str, processes: int, workers: int) -> float:
    """The wall time an evaluation of ``processes`` samples on ``workers`` should take [s].

    :data:`SECONDS_PER_SAMPLE` of the domain per sample, shared by the workers that have
    a core each (more workers than cores run no faster), plus :data:`START_SECONDS`.
    """
    parallel = max(1, min(workers, os.cpu_count() or 1))
    return START_SECONDS + processes * SECONDS_PER_SAMPLE[domain] / parallel


def format_duration(seconds: float) -> str:
    """``2.3 h``, ``18 min``, ``40 s``."""
    if seconds >= 5400:  # from 1.5 h on, in hours
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 60:.0f} min" if seconds >= 120 else f"{seconds:.0f} s"


def check_request(
    domain: str,
    processes: int,
    seed: int,
    workers: int,
    time_budget_s: float | None = None,
) -> None:
    """:class:`SpecError` (exit 2) for an evaluation :func:`evaluate` would refuse.

    Every bound is checked before any work; ``time_budget_s`` given, the run's
    :func:`estimated_seconds` must fit in it.
    """
    if domain not in DOMAINS:
        msg = f"the evaluation domain is inner or lateral, not '{domain}'"
        raise SpecError(msg)
    if not 1 <= processes <= MAX_PROCESSES:
        msg = f"an evaluation takes 1 to {MAX_PROCESSES} processes, got {processes}"
        raise SpecError(msg)
    if not 0 <= seed <= MAX_SEED:
        msg = f"the seed of an evaluation is an integer in [0, 2^32 - 1], got {seed}"
        raise SpecError(msg)
    most = max(os.cpu_count() or 1, 2)
    if not 1 <= workers <= most:
        msg = f"an evaluation runs on 1 to {most} worker processes, got {workers}"
        raise SpecError(msg)
    if time_budget_s is None:
        return
    if not time_budget_s > 0:  # NaN too
        msg = f"the time budget must be a positive number of seconds, got {time_budget_s}"
        raise SpecError(msg)
    estimate = estimated_seconds(domain, processes, workers)
    if estimate > time_budget_s:
        msg = (
            f"an evaluation of {processes} {domain} processes on {workers} worker"
            f"{'s' if workers > 1 else ''} would take about {format_duration(estimate)}"
            f" ({SECONDS_PER_SAMPLE[domain]:g} s a sample and worker, measured), more than"
            f" the time budget of {format_duration(time_budget_s)}: take fewer processes,"
            " more workers, or a larger budget"
        )
        raise ResourceLimitError(msg)


def evaluate(
    domain: str = "inner",
    processes: int = 1000,
    seed: int = EVALUATION_SEED,
    models: Path | None = None,
    workers: int = 2,
    progress: Progress | None = None,
    *,
    noise_free: bool = False,
    time_budget_s: float | None = None,
    gm_floor: Floor | None = None,
) -> Evaluation:
    """DNN-MRFT and the baseline on ``processes`` held-out samples of ``domain`` (module docstring).

    ``models`` is a folder of models (default: the installed ones); ``workers`` worker
    processes fly and identify the samples; ``progress(done, total)`` after each.
    ``noise_free`` flies the same samples without their noise (a study of the method's
    own error). ``time_budget_s`` given, a run estimated to take longer
    (:func:`estimated_seconds`) is refused before any work (:class:`ResourceLimitError`).
    ``gm_floor`` (a module-level function, :data:`~.evaluation_samples.Floor`) gives each
    inner test's own ``|dGM|/GM`` floor, printed beside ``|dGM|/GM`` (``dnnmrft
    evaluate`` has none: n/a; it is not part of the time estimate).
    """
    check_request(domain, processes, seed, workers, time_budget_s)
    begin = time.perf_counter()
    folder = None if models is None else str(models)
    loaded = _models(folder)  # every file checked before any work
    beta = float(loaded.inner_table.beta or NORMALISING_BETA)
    name: DomainName = "inner" if domain == "inner" else "lateral"
    specs = draw_samples(name, processes, seed, beta)
    if noise_free:
        specs = [without_noise(spec) for spec in specs]
    jobs = [(spec, folder, gm_floor) for spec in specs]
    results: list[Sample] = []
    if workers == 1:
        for job in jobs:
            results.append(_job(job))
            if progress is not None:
                progress(len(results), len(jobs))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for sample in pool.map(_job, jobs):
                results.append(sample)
                if progress is not None:
                    progress(len(results), len(jobs))
    samples = tuple(results)
    read = [s for s in samples if s.read_back]
    floor = INNER_PM_FLOOR_DEG if name == "inner" else LATERAL_PM_FLOOR_DEG
    in_domain = tuple(s for s in read if s.in_domain)
    return Evaluation(
        domain=name,
        processes=processes,
        seed=seed,
        models=folder or "installed",
        read_back=len(read),
        dnnmrft=figures(samples, "dnnmrft", floor),
        baseline=figures(samples, "baseline", floor),
        dnnmrft_in_domain=figures(in_domain, "dnnmrft", floor),
        baseline_in_domain=figures(in_domain, "baseline", floor),
        targets=TARGETS,
        in_domain_fraction=float(np.mean([s.in_domain for s in read])) if read else math.nan,
        identify_seconds=float(sum(s.identify_s for s in read)),
        baseline_seconds=float(sum(s.baseline_s for s in read)),
        identify_median_s=order_statistic(np.array([s.identify_s for s in read]), 0.5),
        baseline_median_s=order_statistic(np.array([s.baseline_s for s in read]), 0.5),
        seconds=time.perf_counter() - begin,
        samples=samples,
        noise_free=noise_free,
        requests=figures_of_requests(samples),
    )
