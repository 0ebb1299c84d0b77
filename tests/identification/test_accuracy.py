"""Identification accuracy against the truth, in the default run, on a small fixed set.

Three inner processes (the QDrone's roll of the seed's Table MRFT_OAC_results, a slow
delayed one, a fast one) and two lateral processes (the QDrone's y, a fast delayed one),
each flown as an MRFT test by the package's MRFT simulator
(:func:`~dnnmrft_cli.mrft.simulator.simulate_mrft`) under the planned law, with a relay
bias and measurement noise drawn from fixed seeds, logged at 125 Hz (a decimation of the
500 Hz controller, the samples' rates), read back by the segment finder and identified
with the shipped models. The lateral tests are flown as a user flies them: the true inner
process closed by the PD tuned from its identification, at the beta of the identified
inner class's group, and identified with that inner identification.

The truth each is scored on is the loop as the controller flies it: the true process with
the half controller period of the command's hold as delay (``docs/identification.md``,
and ``dnnmrft evaluate``, which scores its held-out set the same way); for a lateral loop
the true cascade, its inner process held, closed by the inner PD flown. What the method
promises, and the bounds (the model card, ``models/card.md``, section Evaluation, and the
targets beside its figures):

* the joint cost ``J`` (the ISE of ``dnnmrft tune``'s gains for the identified process, on
  the true loop, over the ISE of the optimum for the true loop: seed Eq. Jc) at most 1.06
  on every process, the card's target for the 95th percentile (measured 1.024 inner, 1.016
  lateral over 1000 held-out processes), and at most 1.02 over the set's median, the card's
  target for the median (measured 0.9999 and 1);
* ``|G(j Wm)|`` of the identified model within 3 % of the true loop's at the measured test
  frequency ``Wm = 2 pi / T0`` on every process, the card's target for the median
  (measured 0.7 % inner, 0.46 % lateral).

The identified parameters themselves are not held to the truth: DNN-MRFT promises a
process whose optimal controller is as good on the true loop (``J``), not the same time
constants, and one MRFT cycle does not fix them (here the QDrone's roll comes out with
``T1`` 2 s, the box's edge, against 0.25 s, and ``K`` 394 against 68, at ``J`` 1.014).
Measured values and the command: ``docs/testing.md``, "Identification accuracy".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cache
from typing import Any

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import MrftSegment, find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.ise import gains_ise
from dnnmrft_cli.tuning.optimal import Constraints, tune_loop
from dnnmrft_cli.tuning.results import LATERAL_PM_FLOOR_DEG, tune
from tests.identification.test_pipeline import models_folder

#: The controller's rate and the log's (125 Hz: the sample flights' log rate) [Hz].
CONTROLLER_HZ = 500.0
LOG_DECIMATION = 4
#: The planned law (docs/identification.md, "Class tables"): hold 20 ms, confirmation 5
#: samples (inner) and 10 (lateral); the relay amplitude and the bias (a trim error, as
#: the training data draw in +-0.5 h) and the logged output's noise (training draws up to
#: 10 % of the amplitude).
HOLD_S = 0.02
CONFIRM = {"roll": 5, "y": 10}
H = 0.1
BIAS = 0.1
NOISE = 0.01
#: Steady cycles flown after a transient of three (the training flights fly 10).
CYCLES = 10
#: The card's targets (models/card.md, Evaluation): J's 95th percentile and median, the
#: |G(jW0)| error's median.
J_EACH = 1.06
J_MEDIAN = 1.02
MAGNITUDE_EACH = 0.03

INNER = {
    "qdrone roll": InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009),
    "slow, delayed": InnerProcess(K=5.0, T_prop=0.15, T1=1.0, tau=0.01),
    "fast": InnerProcess(K=200.0, T_prop=0.02, T1=0.5, tau=0.003),
}
#: Lateral loop -> (the inner loop it acts through, its true lateral process).
LATERAL = {
    "qdrone y": ("qdrone roll", LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)),
    "fast, delayed": ("fast", LateralProcess(K=0.5, T2=0.5, tau=0.02)),
}


def _held(process: InnerProcess) -> InnerProcess:
    """The loop as the controller flies it: the command's hold as half a period of delay."""
    return replace(process, tau=float(process.tau) + 0.5 / CONTROLLER_HZ)


def _fly(process: Any, beta: float, loop: str, seed: int) -> list[MrftSegment]:
    """One MRFT test of ``process``, logged and read back: its segment (in a list)."""
    from dnnmrft_cli.mrft.describing_function import predict_limit_cycle

    predicted = predict_limit_cycle(process, beta=beta, h=H)
    period = float(np.max(predicted.period_s))
    amplitude = np.atleast_1d(predicted.amplitude)
    law = MrftParameters(
        beta=beta, h=H, bias=BIAS * H, hold_time_s=HOLD_S, confirm_samples=CONFIRM[loop]
    )
    duration = (3 + CYCLES) * period
    response = simulate_mrft(process, law, dt=1.0 / CONTROLLER_HZ, duration=duration)
    t = response.t[::LOG_DECIMATION]
    u = np.atleast_2d(response.u)[:, ::LOG_DECIMATION]
    y = np.atleast_2d(-response.e)[:, ::LOG_DECIMATION]  # what the controller measured
    y = y + NOISE * amplitude[:, None] * np.random.default_rng(seed).standard_normal(y.shape)
    found = []
    for u_row, y_row in zip(u, y, strict=True):
        segments = find_segments(t, u_row, y_row, reference=np.zeros_like(t), loop=loop)
        full = [s for s in segments if s.last_cycle is not None]
        assert full, f"no MRFT segment read back in the simulated {loop} test"
        found.append(max(full, key=lambda s: s.n_cycles))
    return found


def _response(process: Any, omega: float) -> complex:
    return complex(np.asarray(process.frequency_response(np.array([omega]))).reshape(-1)[0])


@dataclass(frozen=True)
class Score:
    """One identified loop against the truth."""

    j: float
    magnitude_error: float


def _score(true_loop: Any, model: Any, gains: Any, optimum_ise: float, period_s: float) -> Score:
    """``J`` of ``gains`` on the true loop; the model's ``|G|`` error at the test frequency."""
    omega = 2.0 * math.pi / period_s
    magnitude = abs(abs(_response(model, omega)) / abs(_response(true_loop, omega)) - 1.0)
    return Score(gains_ise(true_loop, gains, "step") / optimum_ise, magnitude)


@cache
def scores() -> dict[str, Score]:
    """Every process of the set flown, identified and scored (once per session)."""
    from dnnmrft_cli.identification.identify import IdentificationModels, identify_segment

    models = IdentificationModels.load(models_folder())
    beta = float(models.inner_table.groups[0].beta)
    log_hz = CONTROLLER_HZ / LOG_DECIMATION
    out: dict[str, Score] = {}
    inner_found = {}
    # One BLAS thread: the refinement's small least-squares solves only wait on a second.
    with threadpool_limits(1), np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for seed, (name, process) in enumerate(INNER.items(), start=1):
            (segment,) = _fly(process, beta, "roll", seed)
            found = identify_segment(segment, models, loop="roll", log_rate_hz=log_hz)
            truth = _held(INNER[name])
            optimum = gains_ise(truth, tune("roll", truth).gains, "step")
            out[name] = _score(truth, found.process, found.tuning.gains, optimum, segment.period_s)
            inner_found[name] = found
        for seed, (name, (inner_name, outer)) in enumerate(LATERAL.items(), start=len(INNER) + 1):
            inner = inner_found[inner_name]
            flown_gains = inner.tuning.gains
            group_beta = float(models.lateral_table.group(inner.class_id).beta)
            cascade = LateralCascade(INNER[inner_name], flown_gains, outer)
            (segment,) = _fly(cascade, group_beta, "y", seed=seed)
            found = identify_segment(segment, models, loop="y", inner=inner, log_rate_hz=log_hz)
            assert isinstance(inner.process, InnerProcess)
            assert isinstance(found.process, LateralProcess)
            truth = replace(cascade, inner=_held(INNER[inner_name]))
            best = tune_loop(truth, "pd", "step", Constraints((LATERAL_PM_FLOOR_DEG, 90.0)))
            model = LateralCascade(inner.process, flown_gains, found.process)
            out[name] = _score(truth, model, found.tuning.gains, best.ise, segment.period_s)
    return out


@pytest.mark.parametrize("name", [*INNER, *LATERAL])
def test_each_identified_loop_is_tuned_within_the_cards_j_of_the_truth(name):
    score = scores()[name]
    assert score.j <= J_EACH, f"{name}: J {score.j:.4f}"
    assert score.magnitude_error <= MAGNITUDE_EACH, f"{name}: |G| error {score.magnitude_error:.4f}"


def test_the_median_j_of_the_set_is_within_the_cards_median():
    js = sorted(s.j for s in scores().values())
    assert float(np.median(js)) <= J_MEDIAN, js


def test_a_wrong_identification_fails_the_bounds():
    """The bounds catch a wrong model: the QDrone's roll with the gain doubled."""
    true = _held(INNER["qdrone roll"])
    wrong = replace(true, K=2.0 * true.K)
    optimum = gains_ise(true, tune("roll", true).gains, "step")
    score = _score(true, wrong, tune("roll", wrong).gains, optimum, period_s=0.28)
    assert score.magnitude_error == pytest.approx(1.0, rel=1e-12)  # |2G| / |G| - 1, exactly
    assert score.j > J_EACH
