"""The evaluation's draws of the controller, and the requests' figures on constructed scores.

The figures are checked where the answer is counted by hand: which scores meet a request
(to its tolerance), reach 0.95 of it, hold their bound; order statistics of J and the
margin errors; no-gains cases counted with their reasons; PASS/FAIL against the targets
(a range, a floor, a ceiling; a figure over no tests fails).
"""

from __future__ import annotations

import math

import pytest

from dnnmrft_cli.training.evaluation import Sample, figures_of_requests
from dnnmrft_cli.training.evaluation_requests import (
    RequestScore,
    request_checks,
    request_figures,
)
from dnnmrft_cli.training.evaluation_samples import draw_samples
from dnnmrft_cli.training.flights import RATES, outer_rates

BETA = -0.73


def test_each_sample_draws_its_controllers_as_the_issue_asks():
    specs = draw_samples("lateral", 60, 9, BETA)
    outer_seen, forms = set(), []
    for spec in specs:
        assert spec.outer_conditions is not None
        assert spec.outer_controller is not None
        inner_hz = spec.inner_conditions.controller_hz
        assert spec.inner_controller.rate_hz == inner_hz
        assert spec.inner_controller.derivative == "measured"  # the gyro
        # One vehicle: the lateral test flies the inner loop at the inner rate, its log an
        # integer decimation of it.
        assert spec.outer_conditions.controller_hz == inner_hz
        assert (inner_hz, spec.outer_conditions.log_hz) in RATES
        outer_hz = spec.outer_controller.rate_hz
        assert outer_hz is not None
        assert 50.0 - 1e-9 <= outer_hz <= 250.0 + 1e-9
        ratio = inner_hz / outer_hz
        assert ratio == pytest.approx(round(ratio), rel=1e-12)
        outer_seen.add(outer_hz)
        forms.append(spec.outer_controller.derivative)
    assert forms.count("measured") == forms.count("difference") == 30
    assert len(outer_seen) > 10
    inner = draw_samples("inner", 10, 9, BETA)
    assert [s.inner_controller.derivative for s in inner] == ["measured", "difference"] * 5
    # The rest of the draw is that of the inner domain (one generator per sample).
    assert [s.inner for s in inner] == [s.inner for s in specs[:10]]


def test_outer_rates_are_the_integer_divisions_in_range():
    assert outer_rates(1000.0) == tuple(1000.0 / n for n in range(4, 21))
    assert outer_rates(250.0) == tuple(250.0 / n for n in range(1, 6))
    assert outer_rates(480.0)[0] == 240.0


def _score(
    true_gm: float,
    *,
    lower: float = math.nan,
    j: float = 1.0,
    predicted: float = 1.5,
    stable: bool = True,
) -> RequestScore:
    return RequestScore(
        "y pd-pd --gm 1.5", "gain", 1.5, gains=True, stable=stable, predicted_stable=True,
        true_gm=true_gm, true_pm=30.0, predicted_gm=predicted, predicted_pm=31.0,
        lower_gm=lower, lower_pm=25.0 if not math.isnan(lower) else math.nan, j=j,
    )  # fmt: skip


def test_request_figures_count_what_the_truth_meets():
    scores = [
        _score(1.5 * (1 - 5e-4), lower=1.4, j=1.0),  # meets to the tolerance
        _score(1.45, lower=1.46, j=1.02),  # reaches 0.95 of it; its bound does not hold
        _score(1.40, lower=1.2, j=1.05, predicted=1.4),  # below 0.95 x 1.5 = 1.425
        _score(0.9, lower=1.1, stable=False, j=math.inf),  # unstable
        RequestScore("y pd-pd --gm 1.5", "gain", 1.5, failure="y: refused (lower GM 0.8)"),
        RequestScore("y pd-pd --gm 1.5", "gain", 1.5, failure="y: refused (lower GM 0.3); re-test"),
    ]
    f = request_figures(scores)
    assert (f.tests, f.no_gains, f.unstable) == (6, 2, 1)
    assert f.failures == (("y: refused", 2),)
    assert f.met == pytest.approx(1 / 4)
    assert f.reached == pytest.approx(2 / 4)
    # Bounds: holds, fails, holds, fails (an unstable truth is below any bound).
    assert f.gm_bound_holds == pytest.approx(2 / 4)
    assert f.bounded == 4
    assert f.lower_to_true_gm_median == pytest.approx(1.4 / (1.5 * (1 - 5e-4)))  # 2nd of 3
    assert f.j_median == pytest.approx(1.02)  # 2nd of 4
    assert f.no_optimum == 0
    assert request_figures([*scores, _score(1.6, j=math.nan)]).no_optimum == 1
    assert f.j_p95 == math.inf
    # |dGM|/GM: 5e-4/(1-5e-4), 0.05/1.45, 0 and inf (predicted stable, truth unstable).
    assert f.gm_error_p95 == math.inf
    assert f.gm_error_median == pytest.approx(5e-4 / (1 - 5e-4))
    assert f.pm_error_median_deg == pytest.approx(1.0)


def test_request_checks_judge_each_target():
    good = [_score(1.6, lower=1.4 + 0.01 * i, j=1.0) for i in range(19)]
    good.append(_score(1.6, lower=1.7, j=1.0))  # one bound in twenty misses: 95 %
    checks = {c.figure: c for c in request_checks(request_figures(good))}
    assert checks["true GM >= 1.5, fraction"].passed is True
    assert checks["true GM >= its 95 % lower bound, fraction"].value == pytest.approx(0.95)
    assert checks["true GM >= its 95 % lower bound, fraction"].passed is True
    assert checks["true GM >= its 95 % lower bound, fraction"].target == "in [0.93, 0.98]"
    assert checks["|dGM|/GM, 95th percentile"].passed is False  # 0.1/1.6
    assert checks["gains that destabilise the true loop"].passed is True
    assert checks["no gains"].passed is None
    # Bounds that always hold are looser than they need be: out of the range.
    loose = [_score(1.6, lower=1.2) for _ in range(20)]
    checks = {c.figure: c for c in request_checks(request_figures(loose))}
    assert checks["true GM >= its 95 % lower bound, fraction"].passed is False
    # No bounds at all: the figure is nan and its target fails.
    none = [_score(1.6) for _ in range(5)]
    checks = {c.figure: c for c in request_checks(request_figures(none))}
    assert math.isnan(checks["true GM >= its 95 % lower bound, fraction"].value)
    assert checks["true GM >= its 95 % lower bound, fraction"].passed is False


def test_the_inner_floor_is_judged_on_the_phase_margin():
    floor = [
        RequestScore("roll PM >= 20 deg", "phase", 20.0, gains=True, stable=True,
                     predicted_stable=True, true_gm=3.0, true_pm=pm, predicted_gm=3.1,
                     predicted_pm=20.0, lower_gm=2.0, lower_pm=18.0, j=1.0)
        for pm in (19.96, 19.5, 18.9, 25.0)
    ]  # fmt: skip
    f = request_figures(floor)
    assert f.met == pytest.approx(2 / 4)  # 19.96 is 20 to 0.05 deg
    assert f.reached == pytest.approx(3 / 4)  # 19 deg is 0.95 of 20
    assert f.lower_to_true_gm_median == pytest.approx(2 / 3)
    checks = {c.figure: c for c in request_checks(f)}
    assert checks["lower bound / true GM, median"].passed is True
    assert checks["true PM >= 20 deg, fraction"].passed is False


def test_figures_of_requests_group_by_request_over_the_tests_read_back():
    a = RequestScore("roll PM >= 20 deg", "phase", 20.0, failure="refused")
    b = RequestScore("roll --nominal", "phase", 20.0, failure="refused")
    samples = (
        Sample(0, read_back=True, requests=(a, b)),
        Sample(1, read_back=True, requests=(a, b)),
        Sample(2, read_back=False),
    )
    rows = figures_of_requests(samples)
    assert [r.name for r in rows] == ["roll PM >= 20 deg", "roll --nominal"]
    assert [r.tests for r in rows] == [2, 2]
    assert rows[0].failures == (("refused", 2),)
    assert math.isnan(rows[0].met)


def test_an_evaluation_with_requests_round_trips_and_reads_the_version_before():
    from dnnmrft_cli.training.evaluation import TARGETS, Evaluation, figures

    score = RequestScore("roll PM >= 20 deg", "phase", 20.0, gains=True, stable=True,
                         predicted_stable=True, true_gm=3.0, true_pm=21.0, predicted_gm=3.2,
                         predicted_pm=20.0, lower_gm=2.1, lower_pm=18.5, j=1.01)  # fmt: skip
    refused = RequestScore("roll PM >= 20 deg", "phase", 20.0, failure="roll: refused")
    samples = (
        Sample(0, read_back=True, identified=True, j=1.01, requests=(score,)),
        Sample(1, read_back=True, requests=(refused,)),
    )
    f = figures(samples, "dnnmrft", 20.0)
    result = Evaluation(
        "inner", 2, 9, "test", 2, f, f, f, f, TARGETS, 1.0, 1.0, 1.0, 0.5, 0.5, 2.0, samples,
        requests=figures_of_requests(samples),
    )  # fmt: skip
    again = Evaluation.from_json(result.to_json())
    assert again.to_dict() == result.to_dict()
    assert again.requests[0].failures == (("roll: refused", 1),)
    assert [c.passed for c in again.request_checks()] == [c.passed for c in result.request_checks()]
    older = {**result.to_dict(), "schema": "dnnmrft.evaluate/2"}
    del older["requests"]
    assert Evaluation.from_dict(older).requests == ()
