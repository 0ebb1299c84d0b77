"""The models consistent with a test: the fit's information and ``identify``'s model set.

* :func:`~dnnmrft_cli.identification.refinement.fit_information` against a Monte Carlo:
  the folded samples of a noise-free simulated test are replaced by the exact answer of
  a known model plus white noise, refitted from the truth for many noise draws; the
  spread of the fitted log parameters is what ``sigma^2 (J^T J)^-1`` predicts.
* :func:`~dnnmrft_cli.identification.refinement.independent_samples` against the
  closed form of an AR(1) sequence, ``n (1 - rho) / (1 + rho)``.
* ``identify_segment`` gives every identified loop its set (inner: 4 parameters, the
  centre the identified process), written and read back; a cycle without folded samples
  gets none, with a warning.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from dnnmrft_cli.identification.identify import (
    MODES,
    IdentificationModels,
    LoopIdentification,
    _model_inner,
    identify_segment,
)
from dnnmrft_cli.identification.refinement import (
    MeasuredCycle,
    fit_cycle,
    fit_information,
    independent_samples,
)
from dnnmrft_cli.identification.uncertainty import timing_spread
from dnnmrft_cli.mrft.segments import MrftSegment
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.training.flights import Conditions, fly
from tests.identification.test_pipeline import models_folder

TRUE = InnerProcess(K=20.0, T_prop=0.05, T1=0.4, tau=0.006)
RATE_HZ = 500.0
REPLICATES = 60
#: The Monte Carlo's standard deviations within this fraction of the predicted ones (60
#: draws estimate a standard deviation within about 9 %, one sigma).
SPREAD_RTOL = 0.3


@cache
def _segment(noise: float) -> MrftSegment:
    conditions = Conditions(-0.73, 5, RATE_HZ, RATE_HZ, 0.1, 0.0, noise)
    segment = fly(TRUE, conditions, 5, loop="roll")[0]
    assert segment is not None
    assert segment.cycles.folded is not None
    return segment


def _periodic_cycle() -> MeasuredCycle:
    segment = _segment(0.0)
    assert segment.last_cycle is not None
    base = MeasuredCycle(np.zeros(64), segment.period_s, 0.5, segment.beta)
    assert segment.cycles.folded is not None
    return base.with_folded(segment.cycles.folded)


def test_the_fits_spread_over_noise_draws_is_what_the_information_predicts():
    cycle = _periodic_cycle()
    assert cycle.samples is not None
    phase, _, t = cycle.samples
    point = np.array([TRUE.T_prop, TRUE.T1, TRUE.tau + 0.5 / RATE_HZ])
    k = np.arange(1, 49)
    from dnnmrft_cli.identification.refinement import _harmonics

    harmonics = _harmonics(_model_inner, point[None], cycle.period_s, cycle.duty)
    clean = 2 * np.real(harmonics @ np.exp(2j * np.pi * np.outer(k, phase)))[0]
    clean = 3.0 * clean + 0.2 + 0.1 * t  # a gain, an offset and a drift
    sigma = 0.002 * float(np.std(clean))
    rng = np.random.default_rng(7)
    box = (np.array([0.015, 0.2, 0.0005]), np.array([0.3, 2.0, 0.05]))
    fitted = []
    with threadpool_limits(1), np.errstate(all="ignore"):
        for _ in range(REPLICATES):
            noisy = replace(cycle, samples=(phase, clean + sigma * rng.standard_normal(t.size), t))
            fit = fit_cycle(_model_inner, noisy, [point], box, modes=MODES["inner"], prior=0.0)
            fitted.append(np.log(fit.parameters))
        one = replace(cycle, samples=(phase, clean + sigma * rng.standard_normal(t.size), t))
        info = fit_information(_model_inner, one, point, MODES["inner"])
    assert info is not None
    assert info.sigma == pytest.approx(sigma, rel=0.1)
    assert info.n_independent == pytest.approx(t.size, rel=0.15)
    predicted = np.sqrt(np.diag(np.linalg.inv(info.information))[1:4])
    empirical = np.std(np.array(fitted), axis=0, ddof=1)
    np.testing.assert_allclose(empirical, predicted, rtol=SPREAD_RTOL)


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8])
def test_independent_samples_of_an_ar1_sequence(rho):
    rng = np.random.default_rng(3)
    n = 20000
    x = np.zeros(n)
    e = rng.standard_normal(n)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + e[i]
    expected = n * (1 - rho) / (1 + rho)
    assert independent_samples(x) == pytest.approx(expected, rel=0.15)


def test_a_log_at_the_controllers_rate_places_its_switches_exactly():
    assert timing_spread(500.0, 500.0) == 0.0
    # four ticks a log interval: uniform over four points 2 ms apart
    assert timing_spread(125.0, 500.0) == pytest.approx(np.std([0, 2e-3, 4e-3, 6e-3]))


@cache
def _identified(folded: bool = True) -> LoopIdentification:
    segment = _segment(0.02)
    if not folded:
        segment = replace(segment, cycles=replace(segment.cycles, folded=None))
    models = IdentificationModels.load(models_folder())
    with threadpool_limits(1), np.errstate(all="ignore"):
        return identify_segment(segment, models, loop="roll", log_rate_hz=RATE_HZ)


def test_an_identified_loop_has_its_model_set_centred_on_its_process():
    found = _identified()
    s = found.uncertainty
    assert s is not None
    assert s.center == found.process
    assert s.names == ("K", "T_prop", "T1", "tau")
    assert s.process_at(np.zeros(4)) == found.process
    assert s.sigma > 0
    assert s.n_independent <= found.mrft.cycles.folded.y.size  # type: ignore[union-attr]
    back = LoopIdentification.from_dict(found.to_dict(), "roll.json")
    assert back.uncertainty == s


def test_a_cycle_without_folded_samples_has_no_set_and_says_so():
    found = _identified(folded=False)
    assert found.uncertainty is None
    assert any("no bounds" in w for w in found.warnings)
