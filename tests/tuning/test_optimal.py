"""The seed's QDrone results (Table MRFT_OAC_results, section V and Flight 2 analysis)."""

from __future__ import annotations

import numpy as np
import pytest

from dnnmrft_cli.errors import ConstraintError
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.tuning.cascade import tune_cascade, tune_inner
from dnnmrft_cli.tuning.ise import integral_square_error
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins
from dnnmrft_cli.tuning.optimal import Constraints, tune_loop


@pytest.fixture(scope="module")
def set_one(qdrone_roll, qdrone_y):
    return tune_cascade(qdrone_roll, qdrone_y, "pd-pd")


@pytest.fixture(scope="module")
def pid(qdrone_roll, qdrone_y, set_one):
    cascade = LateralCascade(qdrone_roll, set_one.inner.gains, qdrone_y)
    return tune_loop(cascade, "pid", "ramp"), tune_loop(
        cascade, "pid", "ramp", Constraints(min_gain_margin=1.5)
    )


def _is_local_minimum(process, gains, reference, phase_margin_floor=None):
    """Every gain nudged by +-2 % costs more, unless it breaks the phase-margin bound."""
    loop = GriddedLoop(process)
    base = integral_square_error(
        loop, np.array([gains.kp]), np.array([gains.ki]), np.array([gains.kd]), reference
    )[0]
    for name in ("kp", "ki", "kd"):
        if getattr(gains, name) == 0:
            continue
        for factor in (0.98, 1.02):
            nudged = PidGains(**{**gains.to_dict(), name: getattr(gains, name) * factor})
            k = (np.array([nudged.kp]), np.array([nudged.ki]), np.array([nudged.kd]))
            cost = integral_square_error(loop, *k, reference)[0]
            if (
                phase_margin_floor is not None
                and stability_margins(loop, nudged).phase_margin_deg < phase_margin_floor
            ):
                continue
            assert cost >= base * (1 - 1e-6), (name, factor)


def test_inner_optimum_sits_on_the_phase_margin_bound(qdrone_roll):
    tuned = tune_inner(qdrone_roll)
    assert tuned.margins.phase_margin_deg == pytest.approx(20.0, abs=0.05)
    assert tuned.rule["beta"] == pytest.approx(-0.78, abs=0.02)  # method notes: about -0.78
    _is_local_minimum(qdrone_roll, tuned.gains, "step", phase_margin_floor=20.0 - 1e-6)
    unbounded = tune_loop(qdrone_roll, "pd", "step", Constraints((0.5, 90)))
    assert unbounded.ise < tuned.ise
    assert unbounded.margins.phase_margin_deg < 5  # method notes: about 2 deg


def test_pd_pd_outer_margins_match_the_seed(set_one, qdrone_roll, qdrone_y):
    """Seed: GM 1.30 and PM about 10 deg for the unconstrained PD_in/PD_out."""
    m = set_one.outer.margins
    assert m.gain_margin == pytest.approx(1.30, abs=0.03)
    assert m.phase_margin_deg == pytest.approx(10.0, abs=1.0)
    _is_local_minimum(
        LateralCascade(qdrone_roll, set_one.inner.gains, qdrone_y), set_one.outer.gains, "step"
    )


def test_gains_set_one_on_the_payload_dynamics(set_one, payload_roll, payload_y):
    """Seed Flight 2: Gains Set I on the payload dynamics, PM 3.45 deg and GM 1.12."""
    cascade = LateralCascade(payload_roll, set_one.inner.gains, payload_y)
    m = stability_margins(GriddedLoop(cascade), set_one.outer.gains)
    assert m.stable
    assert m.gain_margin == pytest.approx(1.12, abs=0.02)
    assert m.phase_margin_deg == pytest.approx(3.45, abs=0.5)


def test_gains_set_two_after_reidentification(payload_roll, payload_y):
    """Seed Flight 3: re-tuned on the payload dynamics, about GM 1.3 and PM 10 deg again."""
    m = tune_cascade(payload_roll, payload_y, "pd-pd").outer.margins
    assert m.gain_margin == pytest.approx(1.3, abs=0.06)
    assert m.phase_margin_deg == pytest.approx(10.0, abs=1.5)


def test_pd_pid_ramp_is_close_to_instability_and_robust_tuning_costs_ise(pid):
    """Seed: unconstrained GM 1.038; with GM >= 1.5 the ISE rose 46.78 %."""
    free, robust = pid
    assert 1.0 < free.margins.gain_margin < 1.12
    assert free.ise_increase_pct == 0
    assert robust.margins.gain_margin >= 1.5 * (1 - 1e-3)
    assert 20 < robust.ise_increase_pct < 80
    assert robust.ise_unconstrained == pytest.approx(free.ise)


def test_phase_margin_constraint_holds(qdrone_roll, qdrone_y, set_one):
    cascade = LateralCascade(qdrone_roll, set_one.inner.gains, qdrone_y)
    tuned = tune_loop(cascade, "pd", "step", Constraints((30.0, 90.0)))
    assert tuned.margins.phase_margin_deg >= 30.0 - 0.05


@pytest.mark.parametrize(
    "bad",
    [
        dict(phase_margin_deg=(50.0, 40.0)),
        dict(min_gain_margin=0.9),
        dict(phase_margin_deg=(0.0, 95.0)),
    ],
)
def test_contradictory_constraints(bad):
    with pytest.raises(ConstraintError):
        Constraints(**bad)


@pytest.mark.parametrize(
    "constraints",
    [
        Constraints((0.5, 10.0), min_gain_margin=19.0),  # a small PM forbids a large GM
    ],
)
def test_unreachable_constraints(qdrone_roll, constraints):
    with pytest.raises(ConstraintError):
        tune_loop(qdrone_roll, "pd", "step", constraints)


def test_a_large_gain_and_phase_margin_together_are_reachable_by_a_slow_pd(qdrone_roll):
    """PM 88 deg and GM 19: a PD whose crossover sits far below the lags (GM ~250)."""
    constraints = Constraints((20.0, 90.0), min_gain_margin=19.0, min_phase_margin_deg=88.0)
    tuned = tune_loop(qdrone_roll, "pd", "step", constraints)
    assert constraints.met_by(tuned.margins)
    # the margins are the loop's own, not the rule's: recomputed independently
    again = stability_margins(GriddedLoop(qdrone_roll), tuned.gains)
    assert again.gain_margin >= 19.0
    assert again.phase_margin_deg >= 88.0 - 0.05


def test_phase_margin_constraint_reports_its_cost(qdrone_roll, qdrone_y, set_one):
    """--pm is a robust-tuning constraint: its ISE increase is measured, not hidden."""
    cascade = LateralCascade(qdrone_roll, set_one.inner.gains, qdrone_y)
    tuned = tune_loop(cascade, "pd", "step", Constraints(min_phase_margin_deg=40.0))
    assert tuned.margins.phase_margin_deg >= 40.0 - 0.05
    assert tuned.ise_unconstrained == pytest.approx(set_one.outer.ise, rel=1e-3)
    assert tuned.ise_increase_pct > 10


def test_ramp_needs_an_integral_term(qdrone_roll, qdrone_y, set_one):
    with pytest.raises(ConstraintError):
        tune_loop(LateralCascade(qdrone_roll, set_one.inner.gains, qdrone_y), "pd", "ramp")


def _dense_minimum(process, constraints, n=60):
    """Brute force over the same rule variables: the search must do at least as well."""
    from dnnmrft_cli.tuning.optimal import _Problem

    problem = _Problem(GriddedLoop(process), "pd", "step", constraints)
    lo, hi = constraints.phase_margin_deg
    beta, pm = np.meshgrid(np.linspace(*constraints.beta_range, n), np.radians(np.linspace(lo, hi, n)))
    return float(np.min(problem.cost(np.stack([beta.ravel(), pm.ravel()], axis=1))))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_search_beats_brute_force_across_the_domain(seed):
    from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

    rng = np.random.default_rng(seed)

    def log_uniform(lo, hi):
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    inner = InnerProcess(K=1.0, T_prop=log_uniform(0.015, 0.3), T1=log_uniform(0.2, 2), tau=log_uniform(0.0005, 0.03))
    tuned = tune_inner(inner)
    assert tuned.ise <= _dense_minimum(inner, Constraints((20.0, 90.0))) * (1 + 1e-4)
    outer = LateralProcess(K=1.0, T2=log_uniform(0.2, 6), tau=log_uniform(0.0005, 0.15))
    cascade = LateralCascade(inner, tuned.gains, outer)
    assert tune_loop(cascade, "pd", "step").ise <= _dense_minimum(cascade, Constraints()) * (1 + 1e-4)


SCIPY_CHECK = """
import sys
import dnnmrft_cli as d
roll = d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009)
y = d.LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
d.tune("roll", roll)
d.tune("y", y, inner=roll, structure="pd-pid", gm=1.5)
d.margins("roll", roll, d.PidGains(1.5, 0.0, 0.17))
print(sorted(m for m in sys.modules if m.split(".")[0] == "scipy"))
"""


@pytest.mark.slow
def test_tuning_does_not_import_scipy():
    """scipy.optimize/interpolate cost ~0.5 s of a cold start: tuning runs on numpy alone."""
    import subprocess
    import sys

    from tests.conftest import QDRONE_ROLL

    done = subprocess.run(
        [sys.executable, "-c", SCIPY_CHECK], capture_output=True, text=True, check=True
    )
    assert done.stdout.strip() == "[]"
    command = ["tune", "--loop", "roll", "--process", QDRONE_ROLL, "--no-save"]
    cli = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "dnnmrft_cli", *command],
        capture_output=True,
        text=True,
        check=True,
    )
    imported = [line.rsplit("|", 1)[-1].strip() for line in cli.stderr.splitlines()]
    assert "numpy" in imported
    assert [m for m in imported if m.split(".")[0] == "scipy"] == []
