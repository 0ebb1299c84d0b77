"""What DNN-MRFT identification achieves on held-out processes, beside the baseline.

``dnnmrft evaluate`` and ``benchmarks/identification.py`` (issue "What it must show").

Samples: ``processes`` random processes, log-uniform over the domain's box (not class
points), each with a random gain ``K = c K1`` (``K1`` gives ``|G(j W0)| = 1`` at beta
-0.73, ``c`` log-uniform over :data:`GAIN_RANGE`), a random relay amplitude ``h``
(:data:`RELAY_RANGE`) and random conditions (rates, guards, relay bias, noise:
:func:`.flights.random_conditions`). Each sample draws from its own generator
``default_rng([seed, index])``: the figures do not depend on the workers. The training
data come from seed 0; the default :data:`EVALUATION_SEED` is another.

The controller each sample's gains are tuned for and fly on
(:class:`~dnnmrft_cli.plant.digital.DigitalController`, drawn after the rest so the
draws above stay those of earlier versions): the inner PD at the inner test's rate; for
a lateral sample the outer PD at an integer division of it in 50-250 Hz
(:func:`.flights.outer_rates`, uniform over the divisors), the lateral test flown with
the inner loop at the inner rate. The derivative: even samples a measured rate, odd ones
a backward difference (an inner sample's inner PD; a lateral sample's outer PD, its inner
PD differentiating the measured rate, the gyro).

The truth is the TRUE process flown by that controller (its rates, its zero-order holds,
its derivative form; :mod:`.evaluation_truth`): margins, ISE and the optimum the joint
cost divides by are those of the sampled loop (a lateral cascade lifted to the outer
rate). The tunings are ``dnnmrft tune``'s of the identified model for the same
controller. Besides the figures below, each sample scores the requests of
:mod:`.evaluation_requests` (the inner phase-margin floor, default and ``--nominal``;
the lateral ``--gm 1.5`` with pd-pd and pd-pid) with the issue's targets.

Inner loop (flown as roll): one simulated MRFT test at the inner table's beta, read back
by the segment finder; DNN-MRFT identifies it (:func:`.identify.identify_segment`), the
baseline (:mod:`.baseline`) reads it by the describing function. Then, for each:

* joint cost ``J`` = ISE of its gains (DNN-MRFT's: the ``--nominal`` tuning for the
  controller) on the TRUE loop as flown / ISE of ``dnnmrft tune``'s optimum for it
  (gains in true units, so a gain error counts); gains that destabilise the true loop,
  or no gains at all (identification refused), count as ``J = inf``; ``J_nominal`` is
  the same on the continuous loop (the paper's PID; reported beside, no target);
* ``|G(j W0)|`` error: ``|G_model(j Wm)| / |G_true(j Wm)| - 1`` at the measured test
  frequency ``Wm = 2 pi / T0`` (the baseline's ``G_model`` is the describing function's
  ``pi a0 / (4 h)``);
* class accuracy: the identified class is the lowest-cost class of the true process as
  the test saw it (:func:`.flights.as_flown`: its hold in the delay; as the training
  labels);
* margins: those predicted (``dnnmrft tune`` on the identified model) against those the
  same gains have on the true loop as flown (:func:`~dnnmrft_cli.tuning.margins.stability_margins`):
  ``|dPM|`` [deg] and ``|dGM| / GM``. The baseline predicts only the rule's nominal
  phase margin.

Lateral loop (flown as y, through roll), on cascades with IDENTIFIED inner loops: each
sample draws a true inner and a true lateral process; the inner test is flown and
identified; the lateral test is flown on the true inner process closed by the PD tuned
from that identification (what a user flies) at the beta of the identified inner
class's group, and identified with that inner identification. ``J`` is the ISE of the
outer gains on that true cascade (the true processes, the inner loop closed by the gains
flown) over the ISE of ``dnnmrft tune``'s optimal outer PD for the same true cascade;
the ``|G|`` error, class (the lowest-cost class of the identified inner class's group
on that cascade) and margins are those of the outer loop. The baseline does the same
with its own inner gains and its lateral rule, at that rule's beta. (Against the
optimum of both loops tuned on the truth, the ratio also carries the inner loop's error
and falls below 1 wherever the flown inner gains leave the inner phase-margin box, a
faster inner loop than ``dnnmrft tune`` allows: that is why it is not the figure.)

Percentiles are order statistics (the smallest value with at least the fraction ``q`` of
the samples at or below it), so infinite values stay infinite; samples whose (inner)
test the segment finder cannot read back are left out of every figure and counted.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.domains import DomainName
from dnnmrft_cli.loops import MRFT_BETA
from dnnmrft_cli.serialise import Result
from dnnmrft_cli.training.evaluation_requests import (
    RequestCheck,
    RequestFigures,
    RequestScore,
    order_statistic,
    request_checks,
    request_figures,
)
from dnnmrft_cli.tuning.results import INNER_PM_FLOOR_DEG, LATERAL_PM_FLOOR_DEG

__all__ = [
    "DOMAINS",
    "EVALUATION_SEED",
    "GAIN_RANGE",
    "MAX_PROCESSES",
    "MAX_SEED",
    "RELAY_RANGE",
    "SCHEMA",
    "TARGETS",
    "Check",
    "Evaluation",
    "Figures",
    "Sample",
    "Targets",
    "figures",
    "figures_by_log_rate",
    "figures_of_requests",
    "order_statistic",
]

SCHEMA = "dnnmrft.evaluate/3"
#: ``/1`` wrote an infinite ``J`` (no gains, an unstable loop) as ``null`` (read as NaN);
#: ``/2`` had no requests (read with none) and scored on the process plus half a
#: controller sample of delay.
_READS = ("dnnmrft.evaluate/1", "dnnmrft.evaluate/2")
Array = NDArray[np.float64]
Progress = Callable[[int, int], None]
#: Most processes one evaluation may take (bounded time).
MAX_PROCESSES = 5000
#: Default seed of the held-out samples (training draws from seed 0).
EVALUATION_SEED = 9
#: Largest seed: the seeds are 32-bit words (numpy's ``SeedSequence`` takes any size).
MAX_SEED = 2**32 - 1
#: Range of ``c = |G(j W0)|`` at beta -0.73 (log-uniform): the random gain.
GAIN_RANGE = (1e-2, 1e2)
#: Range of the relay amplitude ``h`` (log-uniform).
RELAY_RANGE = (1e-2, 10.0)
#: The beta the gain is normalised at (the seed's, :data:`~dnnmrft_cli.loops.MRFT_BETA`).
NORMALISING_BETA = MRFT_BETA
INNER_LOOP = "roll"
LATERAL_LOOP = "y"
INNER_CONFIRM = (5, 10)
LATERAL_CONFIRM = (10, 14)
DOMAINS: tuple[DomainName, ...] = ("inner", "lateral")


@dataclass(frozen=True)
class Targets(Result):
    """The issue's targets for DNN-MRFT."""

    j_median: float = 1.02
    j_p95: float = 1.06
    magnitude_error_median: float = 0.03
    phase_margin_error_p95_deg: float = 2.0
    gain_margin_error_p95: float = 0.05


TARGETS = Targets()


@dataclass(frozen=True)
class Sample(Result):
    """The outcome of one sample for DNN-MRFT and for the baseline; ``nan`` where none."""

    index: int
    read_back: bool
    identified: bool = False
    in_domain: bool = False
    j: float = math.nan
    j_baseline: float = math.nan
    #: ``J`` on the continuous loop (the paper's PID, no sampling; module docstring).
    j_nominal: float = math.nan
    j_baseline_nominal: float = math.nan
    magnitude_error: float = math.nan
    magnitude_error_baseline: float = math.nan
    class_correct: bool | None = None
    phase_margin_error_deg: float = math.nan
    gain_margin_error: float = math.nan
    phase_margin_error_baseline_deg: float = math.nan
    phase_margin_deg: float = math.nan
    phase_margin_baseline_deg: float = math.nan
    identify_s: float = 0.0
    baseline_s: float = 0.0
    failure: str = ""
    #: Log rate of the test scored (the lateral test's for a lateral sample) [Hz].
    log_hz: float = math.nan
    #: The controllers the gains were tuned for and scored with: the inner rate, the
    #: outer rate (lateral samples) [Hz], and the derivative form of the loop scored.
    inner_hz: float = math.nan
    outer_hz: float = math.nan
    derivative: str = ""
    #: The requests tuned for and their scores (:mod:`.evaluation_requests`).
    requests: tuple[RequestScore, ...] = ()


@dataclass(frozen=True)
class Figures(Result):
    """One method's figures over the samples read back."""

    method: str
    samples: int
    refused: int
    unstable: int
    j_median: float
    j_p95: float
    j_worst: float
    j_nominal_median: float
    j_nominal_p95: float
    magnitude_error_median: float
    class_accuracy: float
    phase_margin_error_p95_deg: float
    gain_margin_error_p95: float
    phase_margin_error_median_deg: float
    gain_margin_error_median: float
    below_floor: float


@dataclass(frozen=True)
class Check(Result):
    """One figure against its target, beside the baseline's."""

    figure: str
    value: float
    target: float | None
    baseline: float
    passed: bool | None
    beats_baseline: bool | None


@dataclass(frozen=True)
class Evaluation(Result):
    """``dnnmrft.evaluate/3``: the figures of DNN-MRFT and the baseline on one domain."""

    SCHEMA = SCHEMA
    READS = _READS

    domain: DomainName
    processes: int
    seed: int
    models: str
    read_back: int
    dnnmrft: Figures
    baseline: Figures
    #: The same over the samples DNN-MRFT calls in domain (no warning).
    dnnmrft_in_domain: Figures
    baseline_in_domain: Figures
    targets: Targets
    in_domain_fraction: float
    identify_seconds: float
    baseline_seconds: float
    identify_median_s: float
    baseline_median_s: float
    seconds: float
    samples: tuple[Sample, ...] = field(default=(), repr=False, metadata={"json": False})
    #: The tests flown without noise (bias, rates and guards kept): a study of the
    #: method's own error, not the issue's figure.
    noise_free: bool = False
    #: DNN-MRFT's figures per request (:mod:`.evaluation_requests`), in request order.
    requests: tuple[RequestFigures, ...] = ()

    @property
    def time_ratio(self) -> float:
        """Wall time of DNN-MRFT identification over the baseline's, summed over samples.

        The sums include each worker's first identification (its numba compilation).
        """
        if self.baseline_seconds <= 0:
            return math.inf
        return self.identify_seconds / self.baseline_seconds

    @property
    def median_time_ratio(self) -> float:
        """The same ratio of the median times per sample (compilation left out)."""
        if not self.baseline_median_s > 0:
            return math.inf
        return self.identify_median_s / self.baseline_median_s

    def request_checks(self) -> tuple[RequestCheck, ...]:
        """Every request's figures against the issue's targets (``passed`` None: printed)."""
        return tuple(check for f in self.requests for check in request_checks(f))

    def checks(self) -> tuple[Check, ...]:
        """Every figure: DNN-MRFT, its target (if any), the baseline, PASS and beat."""
        d, b, t = self.dnnmrft, self.baseline, self.targets
        rows: list[tuple[str, float, float | None, float, bool]] = [
            ("joint cost J, median", d.j_median, t.j_median, b.j_median, True),
            ("joint cost J, 95th percentile", d.j_p95, t.j_p95, b.j_p95, True),
            ("joint cost J, worst", d.j_worst, None, b.j_worst, True),
            ("J on the continuous loop, median", d.j_nominal_median, None, b.j_nominal_median,
             True),
            ("J on the continuous loop, 95th percentile", d.j_nominal_p95, None,
             b.j_nominal_p95, True),
            ("|G(jW0)| error, median", d.magnitude_error_median, t.magnitude_error_median,
             b.magnitude_error_median, True),
            ("class accuracy", d.class_accuracy, None, b.class_accuracy, False),
            ("|dPM| deg, 95th percentile", d.phase_margin_error_p95_deg,
             t.phase_margin_error_p95_deg, b.phase_margin_error_p95_deg, True),
            ("|dGM|/GM, 95th percentile", d.gain_margin_error_p95, t.gain_margin_error_p95,
             b.gain_margin_error_p95, True),
            ("true PM below the floor, fraction", d.below_floor, None, b.below_floor, False),
        ]  # fmt: skip
        out = []
        for name, value, target, base, lower_better in rows:
            passed = None if target is None else bool(value <= target)
            beats = None
            if lower_better and not math.isnan(base) and not math.isnan(value):
                beats = bool(value < base or value == base == 0)
            out.append(Check(name, value, target, base, passed, beats))
        return tuple(out)


def figures(samples: tuple[Sample, ...], method: str, floor_deg: float) -> Figures:
    """One method's figures (``"dnnmrft"`` or ``"baseline"``) over the samples read back.

    ``below_floor`` is the fraction whose gains give the true loop a phase margin below
    the loop's floor ``floor_deg`` (the phase-margin box ``dnnmrft tune`` keeps): where
    ``J < 1``, that is why.
    """
    read = [s for s in samples if s.read_back]
    base = method == "baseline"

    def column(name: str) -> Array:
        return np.array([float(getattr(s, name)) for s in read], dtype=float)

    j = column("j_baseline" if base else "j")
    j_nominal = column("j_baseline_nominal" if base else "j_nominal")
    magnitude = column("magnitude_error_baseline" if base else "magnitude_error")
    pm = column("phase_margin_error_baseline_deg" if base else "phase_margin_error_deg")
    gm = np.full(len(read), np.nan) if base else column("gain_margin_error")
    classes = [s.class_correct for s in read if s.class_correct is not None]
    accuracy = math.nan if base or not classes else float(np.mean(classes))
    true_pm = column("phase_margin_baseline_deg" if base else "phase_margin_deg")
    refused = int(np.sum(np.isinf(j) & np.isnan(true_pm)))
    unstable = int(np.sum(np.isneginf(true_pm)))
    known = true_pm[~np.isnan(true_pm)]
    below = float(np.mean(known < floor_deg - 0.05)) if known.size else math.nan
    return Figures(
        method=method,
        samples=len(read),
        refused=refused,
        unstable=unstable,
        j_median=order_statistic(j, 0.5),
        j_p95=order_statistic(j, 0.95),
        j_worst=float(np.max(j)) if j.size else math.nan,
        j_nominal_median=order_statistic(j_nominal, 0.5),
        j_nominal_p95=order_statistic(j_nominal, 0.95),
        magnitude_error_median=order_statistic(magnitude, 0.5),
        class_accuracy=accuracy,
        phase_margin_error_p95_deg=order_statistic(pm, 0.95),
        gain_margin_error_p95=order_statistic(gm, 0.95),
        phase_margin_error_median_deg=order_statistic(pm, 0.5),
        gain_margin_error_median=order_statistic(gm, 0.5),
        below_floor=below,
    )


def figures_of_requests(samples: tuple[Sample, ...]) -> tuple[RequestFigures, ...]:
    """DNN-MRFT's figures of each request over the samples read back, in request order."""
    by_name: dict[str, list[RequestScore]] = {}
    for sample in samples:
        if sample.read_back:
            for score in sample.requests:
                by_name.setdefault(score.name, []).append(score)
    return tuple(request_figures(scores) for scores in by_name.values())


def figures_by_log_rate(result: Evaluation, method: str) -> tuple[tuple[float, Figures], ...]:
    """One method's figures over the samples of each log rate, slowest log first."""
    floor = INNER_PM_FLOOR_DEG if result.domain == "inner" else LATERAL_PM_FLOOR_DEG
    rates = sorted({s.log_hz for s in result.samples if s.read_back and math.isfinite(s.log_hz)})
    return tuple(
        (rate, figures(tuple(s for s in result.samples if s.log_hz == rate), method, floor))
        for rate in rates
    )
