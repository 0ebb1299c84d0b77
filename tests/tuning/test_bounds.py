"""Bounds over the models a test cannot reject, and robust gains, against brute force.

The independent check is a dense sample of the set (its boundary sphere, where a margin
monotone in the parameters is extreme), every model's margins computed on its own loop.
"""

from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.errors import ConstraintError, SpecError
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.model_set import ModelSet
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.tuning.bounds import UncertainLoop, check_confidence
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins
from dnnmrft_cli.tuning.results import tune

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.25, tau=0.001)
Y = LateralProcess(K=1.15, T2=1.16, tau=0.0005)
INNER = DigitalController(500.0)
OUTER = DigitalController(250.0)


def _set(process, spread):
    names = ("K", *process.LAGS, "tau")
    whitening = tuple(tuple(spread[i] if i == j else 0.0 for j in range(len(names)))
                      for i in range(len(names)))  # fmt: skip
    return ModelSet(process, names, whitening, 0.01, 1000.0, 1.0)


ROLL_SET = _set(ROLL, (0.05, 0.1, 0.1, 0.3))
Y_SET = _set(Y, (0.05, 0.1, 0.3))


def _sphere(dimension, radius, count, seed=1):
    u = np.random.default_rng(seed).normal(size=(count, dimension))
    return radius * u / np.linalg.norm(u, axis=1, keepdims=True)


def _brute_lowest(model_set, gains, radius, controller=INNER):
    lowest_gm, lowest_pm = np.inf, np.inf
    for u in _sphere(model_set.dimension, radius, 200):
        process = model_set.process_at(u)
        m = stability_margins(GriddedLoop(process, controller=controller), gains)
        lowest_gm, lowest_pm = min(lowest_gm, m.gain_margin), min(lowest_pm, m.phase_margin_deg)
    return lowest_gm, lowest_pm


def test_the_95_percent_bound_is_the_lowest_margin_over_the_set():
    gains = tune("roll", ROLL, controller=INNER).gains
    loop = UncertainLoop(ROLL, ROLL_SET, INNER)
    bounds = loop.bounds(gains)
    gm, pm = _brute_lowest(ROLL_SET, gains, ROLL_SET.radius(0.95))
    # the gradient point is at least as low as 200 random boundary points, and close
    assert bounds.gain_margin.lower_95 <= gm * (1 + 1e-3)
    assert bounds.gain_margin.lower_95 == pytest.approx(gm, rel=0.03)
    assert bounds.phase_margin_deg.lower_95 <= pm + 0.05
    assert bounds.phase_margin_deg.lower_95 == pytest.approx(pm, abs=0.5)
    lo, hi = bounds.gain_margin.interval_90
    assert lo == bounds.gain_margin.lower_95 < bounds.gain_margin.value < hi


def test_robust_gains_hold_the_floor_over_the_set_where_the_nominal_ones_do_not():
    nominal = tune("roll", ROLL, controller=INNER, uncertainty=ROLL_SET, nominal=True)
    robust = tune("roll", ROLL, controller=INNER, uncertainty=ROLL_SET, confidence=0.99)
    radius = ROLL_SET.radius(0.99)
    _, pm_nominal = _brute_lowest(ROLL_SET, nominal.gains, radius)
    _, pm_robust = _brute_lowest(ROLL_SET, robust.gains, radius)
    assert pm_nominal < 19.0  # the point model's 20 deg floor does not hold over the set
    assert pm_robust >= 20.0 - 0.1
    assert robust.robustness is not None
    assert robust.robustness.met
    assert robust.robustness.ise_increase_pct > 0.0  # robustness costs ISE
    assert nominal.robustness is None
    assert nominal.bounds is not None  # still reported


def test_a_lateral_request_holds_over_both_loops_sets():
    robust = tune(
        "y", Y, inner=ROLL, gm=1.5, controller=OUTER, inner_controller=INNER,
        uncertainty=Y_SET, inner_uncertainty=ROLL_SET,
    )  # fmt: skip
    assert robust.robustness is not None
    assert robust.robustness.met
    assert robust.robustness.gain_margin >= 1.5 * (1 - 1e-3)
    assert robust.bounds is not None
    assert robust.bounds.gain_margin.lower_95 >= robust.robustness.gain_margin


def test_an_unmet_request_is_a_warning_with_the_best_bound():
    wide = _set(ROLL, (0.1, 0.2, 0.2, 0.4))
    result = tune("roll", ROLL, controller=INNER, uncertainty=wide, gm=15.0)
    assert result.robustness is not None
    assert not result.robustness.met
    assert result.robustness.gain_margin < 15.0
    assert result.robustness.rounds > 1  # it tried harder before giving up
    assert any("no gains meet gain margin 15" in w for w in result.warnings)
    assert any("a longer test" in w for w in result.warnings)
    # what it returns is the closest it found: at least the nominal tuning's bound
    nominal = tune("roll", ROLL, controller=INNER, uncertainty=wide, gm=15.0, nominal=True)
    loop = UncertainLoop(ROLL, wide, INNER)
    assert result.robustness.gain_margin >= loop.lower_bounds(nominal.gains, 0.99)[0] - 1e-9


def test_gains_that_destabilise_a_model_of_the_set_are_refused():
    huge = _set(ROLL, (1.5, 2.0, 2.0, 3.0))
    with pytest.raises(ConstraintError, match="keep every model the test allows stable"):
        tune("roll", ROLL, controller=INNER, uncertainty=huge)


@pytest.mark.parametrize("bad", [0.5, 1.0, 1.5, float("nan"), -1.0, True])
def test_confidence_outside_the_open_interval_is_refused(bad):
    with pytest.raises(SpecError):
        check_confidence(bad)
    with pytest.raises(SpecError):
        tune("roll", ROLL, confidence=bad)


def test_a_set_that_leaves_the_bound_below_1_1_says_what_to_change():
    loose = _set(ROLL, (0.5, 0.6, 0.6, 1.8))  # tau within a factor 19 at 95 %
    result = tune("roll", ROLL, controller=INNER, uncertainty=loose, nominal=True)
    assert result.bounds is not None
    assert result.bounds.gain_margin.lower_95 < 1.1
    assert any("cannot vouch for these gains" in w for w in result.warnings)
    assert any("fly a longer test" in w for w in result.warnings)
    tight = tune("roll", ROLL, controller=INNER, uncertainty=ROLL_SET, nominal=True)
    assert tight.bounds is not None
    assert tight.bounds.gain_margin.lower_95 >= 1.1
    assert not any("cannot vouch" in w for w in tight.warnings)
