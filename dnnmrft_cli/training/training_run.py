"""What a training run is asked for and what it produced (``dnnmrft.train/1``)."""

from __future__ import annotations

from dataclasses import dataclass

from dnnmrft_cli.serialise import Result

__all__ = ["DomainReport", "TrainingPlan", "TrainingRun"]


@dataclass(frozen=True)
class TrainingPlan(Result):
    """Sizes of one training run."""

    quick: bool
    inner_offgrid: int
    inner_runs: int
    lateral_offgrid: int
    lateral_runs: int
    epochs: int
    hidden: tuple[int, ...]
    seed: int = 0


@dataclass(frozen=True)
class DomainReport(Result):
    """What one domain's training produced and cost."""

    domain: str
    classes: int
    processes: int
    samples: int
    lost: int
    train_accuracy: float
    seconds: float


@dataclass(frozen=True)
class TrainingRun(Result):
    """The outcome of :func:`train_models`."""

    SCHEMA = "dnnmrft.train/1"

    folder: str
    plan: TrainingPlan
    tables_seconds: float
    inner: DomainReport | None
    lateral: DomainReport | None
    seconds: float


