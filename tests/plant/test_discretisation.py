from __future__ import annotations

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.errors import PhysicalRangeError
from dnnmrft_cli.plant.discretisation import zoh_discretise
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

EPS = float(np.finfo(float).eps)


def _step(disc, index, u):
    """Run one discretised process on the input sequence u; return the outputs."""
    n = disc.order
    d = int(disc.delay_steps[index])
    x = np.zeros(n)
    hist = np.zeros(u.size + d + 1)  # hist[j] = u[j - d - 1]
    hist[d + 1 :] = u
    y = np.empty(u.size)
    for k in range(u.size):
        y[k] = x[0]
        now = hist[k + 1]  # u[k-d]
        prev = hist[k]  # u[k-d-1]
        x = disc.phi[index] @ x + disc.gamma_now[index] * now + disc.gamma_prev[index] * prev
    return y


def test_without_delay_matches_scipy_zoh():
    p = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0)
    a, b, c = p.state_space()
    ad, bd, _, _, _ = scipy.signal.cont2discrete((a[0], b[0][:, None], c[None, :], 0), 0.004, "zoh")
    disc = zoh_discretise(p, 0.004)
    # Two matrix exponentials (ours, scipy's): entries to 1e-12 of themselves, or to
    # 100 eps of the largest (a tiny entry carries the rounding of the large ones).
    np.testing.assert_allclose(disc.phi[0], ad, rtol=1e-12, atol=100 * EPS * np.abs(ad).max())
    gamma_atol = 100 * EPS * np.abs(bd).max()
    np.testing.assert_allclose(disc.gamma_now[0], bd[:, 0], rtol=1e-12, atol=gamma_atol)
    np.testing.assert_allclose(disc.gamma_prev[0], 0.0, atol=gamma_atol)


@settings(max_examples=15, deadline=None)
@given(tau=st.floats(0.0, 0.012), seed=st.integers(0, 1000))
def test_fractional_delay_is_exact_against_a_fine_step(tau, seed):
    """A held input, simulated at dt and at dt/50 with the delay on the fine grid."""
    dt, fine = 0.002, 50
    tau = round(tau / (dt / fine)) * (dt / fine)
    p = LateralProcess(K=2.0, T2=0.3, tau=tau)
    u = np.random.default_rng(seed).normal(size=60)
    coarse = _step(zoh_discretise(p, dt), 0, u)
    fine_y = _step(zoh_discretise(p, dt / fine), 0, np.repeat(u, fine))[::fine]
    np.testing.assert_allclose(coarse, fine_y, rtol=1e-9, atol=1e-9)


def test_batch_equals_single():
    k = np.array([1.0, 68.0])
    batch = InnerProcess(
        K=k,
        T_prop=np.array([0.02, 0.064]),
        T1=np.array([0.5, 0.25]),
        tau=np.array([0.0031, 0.0009]),
    )
    disc = zoh_discretise(batch, 0.001)
    for i in range(2):
        single = zoh_discretise(
            InnerProcess(K=k[i], T_prop=batch.T_prop[i], T1=batch.T1[i], tau=batch.tau[i]), 0.001
        )
        np.testing.assert_allclose(
            disc.phi[i], single.phi[0], rtol=1e-13, atol=100 * EPS * np.abs(single.phi[0]).max()
        )
        gamma_atol = 100 * EPS * np.abs(single.gamma_prev[0]).max()
        np.testing.assert_allclose(
            disc.gamma_prev[i], single.gamma_prev[0], rtol=1e-12, atol=gamma_atol
        )
        assert disc.delay_steps[i] == single.delay_steps[0]
    assert list(disc.delay_steps) == [3, 0]


def test_bad_step():
    with pytest.raises(PhysicalRangeError):
        zoh_discretise(LateralProcess(K=1.0, T2=1.0, tau=0.0), 0.0)


def test_expm_batch_matches_scipy_on_stiff_and_mixed_matrices():
    import scipy.linalg

    from dnnmrft_cli.plant.discretisation import expm_batch

    rng = np.random.default_rng(3)
    # Companion matrices of the SOIPTD domain (lags 0.015..2 s) at steps 1e-4..1 s, and
    # random dense ones with norms from 1e-6 to 50.
    mats = []
    for _ in range(40):
        t_prop, t1 = np.exp(rng.uniform(np.log([0.015, 0.2]), np.log([0.3, 2.0])))
        a = np.array([[0, 1, 0], [0, 0, 1], [0, -1 / (t_prop * t1), -(t_prop + t1) / (t_prop * t1)]])
        m = np.zeros((4, 4))
        m[:3, :3] = a
        m[2, 3] = 1.0
        mats.append(m * 10 ** rng.uniform(-4, 0))
    mats += [rng.standard_normal((4, 4)) * 10 ** rng.uniform(-6, 1.7) for _ in range(40)]
    batch = np.stack(mats)
    got = expm_batch(batch)
    for m, e in zip(batch, got, strict=True):
        want = scipy.linalg.expm(m)
        assert np.allclose(e, want, rtol=1e-11, atol=1e-13 * np.abs(want).max())
