"""The models consistent with a test: the fit's :class:`~dnnmrft_cli.plant.model_set.ModelSet`.

At the final fit the folded samples' residual and its Jacobian
(:func:`~.refinement.fit_information`, over ``log K``, the logs of the time constants
and of the delay, and the linear nuisances) give the covariance
``sigma^2 (J^T J)^-1``, ``sigma^2 = RSS / (n_indep - k)`` with ``k`` the parameters
fitted and the switches the fit placed. The domain's box is what is known of the vehicle
besides the test, taken as a weak prior (the variance of a uniform distribution over the
box's log range, ``width^2 / 12``, on each time constant and the delay), so that a
direction the test does not see stays within the domain's spread instead of growing
without bound. The nuisances are marginalised out; ``W`` is the Cholesky factor of the
rest, its delay row turned from the fit's delay (the process's and the test's hold) to
the process's. :data:`CALIBRATION` widens the threshold for what the linearised white
noise model leaves out (docs/identification.md, "The models consistent with a test").
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.identification.domains import Box
from dnnmrft_cli.identification.refinement import MeasuredCycle, Model, fit_information
from dnnmrft_cli.plant.model_set import ModelSet
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

__all__ = ["CALIBRATION", "model_set", "timing_spread"]

Array = NDArray[np.float64]
#: The factor on ``Phi^-1(confidence)`` per domain, calibrated on simulated tests
#: (``python benchmarks/model_set_coverage.py``; docs/identification.md).
CALIBRATION = {"inner": 0.8, "lateral": 1.5}
#: The weight of the switches' unresolved timing (:func:`timing_spread`) on the delay.
TIMING_WEIGHT = 0.3


def model_set(
    model: Model,
    cycle: MeasuredCycle,
    fitted: Array,
    modes: tuple[int, ...],
    free_switches: int,
    center: InnerProcess | LateralProcess,
    box: Box | None,
    timing_s: float = 0.0,
) -> tuple[ModelSet | None, str]:
    """The set around ``center`` from the fit at ``fitted`` (the fit's parameters, seconds).

    ``center`` is the identified process (its delay the process's); ``fitted`` the
    parameters the model was fitted with (its delay with the test's hold). ``box`` is
    the domain's prior (``None``: none). ``timing_s`` is the standard deviation [s] of
    the common shift of the log's switches that the samples cannot resolve (a log
    slower than the controller: :func:`timing_spread`), added to the delay's variance.
    ``(None, why)`` where the set cannot be
    computed (the fit had no folded samples, too few of them, or a singular Jacobian).
    """
    kind = "inner" if isinstance(center, InnerProcess) else "lateral"
    info = fit_information(model, cycle, fitted, modes, free_switches)
    if info is None:
        return None, (
            "no bounds on the margins: the fit's residual cannot give the models consistent"
            " with the test (no folded samples, or too few for the parameters)"
        )
    p = fitted.size
    m = 1 + p
    information = info.information.copy()
    if box is not None:
        widths = np.log(np.asarray(box.highs, dtype=float) / np.asarray(box.lows, dtype=float))
        information[1:m, 1:m] += np.diag(12.0 / widths**2)
    try:
        covariance = np.linalg.inv(information)[:m, :m]
        covariance = 0.5 * (covariance + covariance.T)
        covariance[-1, -1] += (TIMING_WEIGHT * timing_s / float(fitted[-1])) ** 2
        factor = np.linalg.cholesky(covariance)
    except np.linalg.LinAlgError:
        factor = None
    if factor is None or not np.all(np.isfinite(factor)):
        return None, "no bounds on the margins: the fit's Jacobian is singular at its optimum"
    scale = np.ones(m)
    scale[-1] = float(fitted[-1]) / float(center.tau)  # d log(tau - hold) / d log tau
    names = ("K", *(_names(center)))
    return ModelSet(
        center, names, tuple(map(tuple, scale[:, None] * factor)), info.sigma,
        info.n_independent, CALIBRATION[kind],
    ), ""  # fmt: skip


def timing_spread(log_rate_hz: float, test_rate_hz: float) -> float:
    """The standard deviation [s] of where a log's switches lie that no fit resolves.

    A switch made on one of the ``D`` controller ticks of a log interval ``D / f`` lies
    anywhere among them: ``sqrt((D^2 - 1) / 12) / f``, 0 for a log at the controller's
    rate; where the period is a whole number of log intervals every switch shares that
    error, so the cycles do not average it (docs/identification.md, "Refinement").
    """
    ticks = max(test_rate_hz / log_rate_hz, 1.0)
    return math.sqrt((ticks**2 - 1.0) / 12.0) / test_rate_hz


def _names(process: InnerProcess | LateralProcess) -> tuple[str, ...]:
    return ("T_prop", "T1", "tau") if isinstance(process, InnerProcess) else ("T2", "tau")
