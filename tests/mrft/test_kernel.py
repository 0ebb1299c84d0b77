"""The compiled MRFT simulator against the numpy one (the same law, plant and cascade)."""

import numpy as np
import pytest

from dnnmrft_cli.mrft.kernel import simulate_mrft_compiled
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

LAWS = [
    MrftParameters(beta=-0.73, h=0.06),
    MrftParameters(beta=-0.5, h=1.0, bias=0.3, hold_time_s=0.0, confirm_samples=1),
    MrftParameters(beta=0.2, h=0.5, bias=-0.1, hold_time_s=0.05, confirm_samples=10),
]


@pytest.mark.parametrize("law", LAWS)
def test_inner_batch_matches_the_numpy_simulator(law):
    p = InnerProcess(
        K=np.array([68.0, 5.0, 300.0]),
        T_prop=np.array([0.064, 0.3, 0.015]),
        T1=np.array([0.2494, 2.0, 0.2]),
        tau=np.array([0.0009, 0.03, 0.0123]),
    )
    want = simulate_mrft(p, law, dt=1 / 480, duration=4.0, setpoint=[0.0, 0.01, -0.02])
    got = simulate_mrft_compiled(p, law, dt=1 / 480, duration=4.0, setpoint=[0.0, 0.01, -0.02])
    assert np.array_equal(got.u, want.u)
    # Two summation orders of the same recursion: rounding of each signal's own size.
    for mine, theirs in ((got.y, want.y), (got.e, want.e)):
        for row, want_row in zip(mine, theirs, strict=True):
            atol = 1e-9 * np.abs(want_row).max()
            np.testing.assert_allclose(row, want_row, rtol=1e-9, atol=atol)


def test_single_cascade_matches_the_numpy_simulator():
    inner = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
    c = LateralCascade(inner, PidGains(1.5, 0.1, 0.17), LateralProcess(K=1.15, T2=1.16, tau=0.06))
    law = MrftParameters(beta=-0.73, h=1.0, confirm_samples=10)
    want = simulate_mrft(c, law, dt=1 / 250, duration=6.0)
    got = simulate_mrft_compiled(c, law, dt=1 / 250, duration=6.0)
    assert got.y.shape == want.y.shape == (1501,)
    assert np.array_equal(got.u, want.u)
    np.testing.assert_allclose(got.y, want.y, rtol=1e-9, atol=1e-9 * np.abs(want.y).max())
