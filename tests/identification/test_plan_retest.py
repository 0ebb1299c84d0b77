"""``plan`` says what would tighten a loose bound of the last test, and by how much.

The set's width scales as ``sigma / sqrt(n)``: the test ``k`` times longer the plan asks
for must bring the 95 % bound within 20 % of the value at that scaling, and ``k - 1``
must not.
"""

from __future__ import annotations

import math
import re

import pytest

import dnnmrft_cli as d
from dnnmrft_cli.identification.plan import LOOSE_BOUND

BAG = "samples/flights/qdrone_mrft.bag"


@pytest.mark.slow
def test_a_loose_bound_asks_for_a_longer_test_that_would_tighten_it(tmp_path):
    result = d.identify(BAG, loops=["roll"], workspace=tmp_path)
    bounds = result.loops[0].tuning.bounds
    assert bounds is not None
    gm = bounds.gain_margin
    plan = d.plan(workspace=tmp_path, loops=["roll"])
    advice = [w for w in plan.loops[0].warnings if "bounds the gain margin" in w]
    ratio = gm.lower_95 / gm.value
    if ratio >= LOOSE_BOUND:
        assert not advice
        return
    assert len(advice) == 1
    k = int(re.search(r"a test about (\d+)x longer", advice[0]).group(1))
    width = 1.0 - ratio
    assert width / math.sqrt(k) <= 1.0 - LOOSE_BOUND + 1e-9
    assert k == 2 or width / math.sqrt(k - 1) > 1.0 - LOOSE_BOUND


def test_no_advice_without_an_identification(tmp_path):
    plan = d.plan(workspace=tmp_path, loops=["roll"])
    assert not [w for w in plan.loops[0].warnings if "bounds the gain margin" in w]
