"""The seed's pipeline with DNN-MRFT identification (``dnnmrft_cli.training.pipeline_*``).

The library's :mod:`~dnnmrft_cli.training.pipeline_truth`, ``pipeline_check`` and
``pipeline_run``; ``docs/identification_pipeline.py`` prints their run (its options and
its doc section are checked at the end).

With the shipped models (``models/``; skipped with the reason while it has no
``manifest.json``, a failure under ``CI=true``; ``DNNMRFT_TEST_MODELS=DIR`` runs them on
another folder written by ``dnnmrft train``): identifying the sample MRFT flights gives
gains within ``J <= 1.05`` of the optimum on the true process as the controller flies it
(the effective process: the sampling hold included), and the figure-eight flown with the
identified gains is within 10 % of the RMSE with gains tuned on that true process,
without and with the payload. (Against ``flight_gains``, tuned on the nominal
linearisation, a perfect identification of the loop as flown is over 10 % off on the QDrone:
tested below.)

Without models: the scoring, against independent oracles (a true tuning scores
1, the hold model against a time-domain simulation of the sampled controller, the
reference flight against the sample figure-eight's manifest).
"""

from __future__ import annotations

import json
import os
import runpy
import subprocess
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.sim.vehicle import PRESETS
from dnnmrft_cli.training.pipeline_check import (
    FIGURE8_SEED,
    J_TARGET,
    LOOPS,
    RMSE_TOLERANCE,
    VehicleIdentification,
    compare_flights,
    effective_gains,
    fly_figure8,
    identify_vehicle,
    rmse,
)
from dnnmrft_cli.training.pipeline_run import cost_rows
from dnnmrft_cli.training.pipeline_truth import (
    loop_cost,
    simulator_check,
    true_tuning,
    truths,
)

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "docs" / "identification_pipeline.py"
FLIGHTS = ROOT / "samples" / "flights"
MODELS = ROOT / "models"
#: A models folder to run the model tests on instead of the shipped one.
MODELS_ENV = "DNNMRFT_TEST_MODELS"
EPS = float(np.finfo(float).eps)


def models_folder(shipped: Path = MODELS) -> Path | None:
    """The models to test: ``$DNNMRFT_TEST_MODELS``, else ``shipped`` (None: installed).

    Skips while the shipped folder has no manifest (fails under CI, which needs them).
    """
    chosen = os.environ.get(MODELS_ENV)
    if chosen:
        return Path(chosen)
    if not (shipped / "manifest.json").is_file():
        reason = f"{shipped} has no manifest.json: the shipped models are not there yet"
        if os.environ.get("CI", "").strip().lower() == "true":
            pytest.fail(f"{reason}; CI needs it", pytrace=False)
        pytest.skip(reason)
    return None


@pytest.fixture(scope="module")
def identified() -> Callable[[str], VehicleIdentification]:
    """The vehicle's sample MRFT flight identified and tuned (once per module)."""
    from dnnmrft_cli.identification.identify import IdentificationModels

    models = IdentificationModels.load(models_folder())
    done: dict[str, VehicleIdentification] = {}

    def get(name: str) -> VehicleIdentification:
        if name not in done:
            done[name] = identify_vehicle(name, models, FLIGHTS)
        return done[name]

    return get


# --------------------------------------------------------------------- with the models


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "loop"),
    [
        (v, loop)
        for v in ("qdrone", "qdrone-payload")
        for loop in ("roll", "pitch", "altitude", "x", "y")
    ],
)
def test_the_identified_gains_are_within_j_of_the_optimum(
    name: str, loop: str, identified: Callable[[str], VehicleIdentification]
) -> None:
    rows = cost_rows(identified(name))
    assert [r.loop for r in rows] == list(LOOPS)  # every loop of the flight identified
    row = next(r for r in rows if r.loop == loop)
    shown = (round(row.j_effective, 4), round(row.j_nominal, 4))
    assert row.j_effective <= J_TARGET, f"{loop} J (effective, nominal): {shown}"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["qdrone", "qdrone-payload"])
def test_the_figure_eight_with_identified_gains_is_within_ten_percent(
    name: str, identified: Callable[[str], VehicleIdentification]
) -> None:
    flights = compare_flights(identified(name))
    assert flights.reference.status == "ok"
    assert flights.effective_reference.status == "ok"
    assert flights.identified.status == "ok"
    ratios = f"{flights.ratio_effective:.3f} (to the nominal-tuned gains {flights.ratio:.3f})"
    within = abs(flights.ratio_effective - 1.0) <= RMSE_TOLERANCE
    assert within, f"RMSE identified / RMSE tuned on the effective process: {ratios}"


# --------------------------------------------------------------------- without models


@pytest.mark.slow
def test_a_perfect_identification_misses_the_nominal_reference_flight() -> None:
    """Why the RMSE target is held against gains tuned on the effective process.

    Gains tuned on the loop as flown (the sampling hold included) are softer than those
    tuned on the nominal linearisation, and fly the QDrone figure-eight more than 10 %
    worse: no identification of what the log holds can meet the nominal reference.
    """
    from dnnmrft_cli.sim.gains import flight_gains

    vehicle = PRESETS["qdrone"]
    nominal = fly_figure8(vehicle, *flight_gains(vehicle))
    perfect = fly_figure8(vehicle, *effective_gains(vehicle))
    ratio = rmse(perfect) / rmse(nominal)
    assert ratio > 1.0 + RMSE_TOLERANCE


def test_the_models_are_required_under_ci(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(MODELS_ENV, raising=False)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI needs it"):
        models_folder(tmp_path)
    monkeypatch.delenv("CI")
    with pytest.raises(pytest.skip.Exception, match=r"no manifest\.json"):
        models_folder(tmp_path)
    (tmp_path / "manifest.json").write_text("{}", encoding="utf-8")
    assert models_folder(tmp_path) is None  # the installed models


@pytest.mark.slow
@pytest.mark.parametrize("truth", ["nominal", "effective"])
def test_a_tuning_on_the_truth_scores_one_and_a_halved_one_more(truth: str) -> None:
    world = truths(PRESETS["qdrone"])[truth]
    for loop in ("roll", "altitude", "y"):
        own = true_tuning(loop, world)
        cost = loop_cost(loop, own, world)
        assert cost.j == pytest.approx(1.0, abs=1e-9)
        assert cost.cascade is None or cost.cascade == pytest.approx(1.0, abs=1e-9)
        assert cost.pm_deg == pytest.approx(own.margins.phase_margin_deg, abs=0.05)
        g = own.gains
        halved = PidGains(kp=0.5 * g.kp, ki=0.5 * g.ki, kd=0.5 * g.kd)
        slower = loop_cost(loop, replace(own, gains=halved), world)
        assert slower.j > 1.05  # slower gains inside the box cost more


def test_the_effective_process_adds_the_holds() -> None:
    vehicle = PRESETS["qdrone"]
    nominal, effective = (truths(vehicle)[k] for k in ("nominal", "effective"))
    t_in, t_out = 1.0 / vehicle.inner_hz, 1.0 / vehicle.outer_hz
    assert effective.roll.tau - nominal.roll.tau == pytest.approx(t_in / 2)
    assert effective.altitude.tau - nominal.altitude.tau == pytest.approx(t_out / 2)
    assert effective.y.tau - nominal.y.tau == pytest.approx((t_out - t_in) / 2)
    assert effective.y.K == nominal.y.K
    assert effective.roll.T1 == nominal.roll.T1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["qdrone", "qdrone-payload"])
@pytest.mark.parametrize(("loop", "omega"), [("roll", 25.0), ("altitude", 15.0), ("y", 11.0)])
def test_the_effective_process_is_what_the_simulator_flies(
    name: str, loop: str, omega: float
) -> None:
    """The nonlinear simulator's small-signal response, near each loop's crossover.

    The effective process is within 0.05 deg of it; the nominal one misses the holds.
    """
    c = simulator_check(PRESETS[name], loop, omega)
    assert abs(c.phase_error_effective_deg) < 0.05
    assert abs(c.phase_error_nominal_deg) > 0.4
    assert abs(c.magnitude_error_effective) < 0.01


def sampled_ise(
    process: InnerProcess, gains: PidGains, rate_hz: float, dt: float = 1e-4, end: float = 4.0
) -> float:
    """ISE of a unit step with the PD sampled at ``rate_hz`` and its output held.

    An oracle independent of ``tuning.ise`` and of the half-period model: the SOIPTD
    ``T_prop T1 y''' + (T_prop + T1) y'' + y' = K u(t - tau)`` integrated exactly over
    steps of ``dt`` (matrix exponential), ``u = kp (1 - y) - kd y'`` computed from the
    state at each controller tick and held until the next one (as the simulator's
    controller: rates measured, not differenced).
    """
    from scipy.linalg import expm

    k, a, b, tau = float(process.K), float(process.T_prop), float(process.T1), float(process.tau)
    system = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0 / (a * b), -(a + b) / (a * b)]])
    block = np.zeros((4, 4))
    block[:3, :3] = system * dt
    block[:3, 3] = np.array([0.0, 0.0, k / (a * b)]) * dt
    exact = expm(block)
    step, kick = exact[:3, :3], exact[:3, 3]
    lag, every = round(tau / dt), round(1.0 / (rate_hz * dt))
    # Whole numbers of steps, to the rounding of the products: a few eps of the value.
    assert abs(lag * dt - tau) <= 4 * EPS * tau
    assert abs(every * dt * rate_hz - 1.0) <= 4 * EPS
    delayed = [0.0] * lag
    x = np.zeros(3)
    total = 0.0
    u = 0.0
    for n in range(round(end / dt)):
        e = 1.0 - x[0]
        total += e * e * dt
        if n % every == 0:
            u = gains.kp * e - gains.kd * x[1]
        delayed.append(u)
        x = step @ x + kick * delayed.pop(0)
    return total


@pytest.mark.slow
@pytest.mark.parametrize(("name", "loop"), [("qdrone", "roll"), ("qdrone-payload", "roll")])
def test_the_effective_joint_cost_is_that_of_the_sampled_controller(name: str, loop: str) -> None:
    """Gains tuned on the nominal process, against those tuned on the effective one.

    The sampled loop's ISE ratio (time-domain oracle) is the effective J, not the
    nominal one (which is exactly 1 for the nominal optimum).
    """
    vehicle = PRESETS[name]
    worlds = truths(vehicle)
    on_nominal = true_tuning(loop, worlds["nominal"])
    on_effective = true_tuning(loop, worlds["effective"])
    j_effective = loop_cost(loop, on_nominal, worlds["effective"]).j
    plant = worlds["nominal"].loop(loop)
    assert isinstance(plant, InnerProcess)
    oracle = sampled_ise(plant, on_nominal.gains, vehicle.inner_hz) / sampled_ise(
        plant, on_effective.gains, vehicle.inner_hz
    )
    assert oracle == pytest.approx(j_effective, abs=3e-3)
    assert abs(oracle - 1.0) > 3 * abs(oracle - j_effective)  # the nominal J (1) is further


@pytest.mark.slow
def test_the_reference_flight_is_the_sample_figure_eight() -> None:
    """``flight_gains`` with the sample's seed flies what samples/flights recorded."""
    from dnnmrft_cli.sim.gains import flight_gains

    manifest = json.loads((ROOT / "samples" / "flights" / "manifest.json").read_text("utf-8"))
    recorded = {f["name"]: f for f in manifest["flights"]}
    for name in ("qdrone", "qdrone-payload"):
        entry = recorded[f"{name}_figure8"]
        assert entry["seed"] == FIGURE8_SEED[name]
        vehicle = PRESETS[name]
        gains, sources = flight_gains(vehicle)
        flown = rmse(fly_figure8(vehicle, gains, sources))
        assert flown == pytest.approx(entry["metrics"]["rmse_plane_m"], rel=1e-4)


# --------------------------------------------------------------------- the runner


def test_the_script_runs_and_lists_its_options() -> None:
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--help"],
        capture_output=True, text=True, check=False, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: identification_pipeline.py")
    for option in ("--models", "--json", "--attribute", "--refly", "--sensitivity"):
        assert option in done.stdout
    assert "--write-doc" in done.stdout
    assert "--label" in done.stdout


def test_the_doc_section_is_replaced_and_the_rest_kept(tmp_path: Path) -> None:
    script = runpy.run_path(str(SCRIPT))  # the runner's doc writer (not run as __main__)
    heading, write_doc = script["DOC_HEADING"], script["write_doc"]
    doc = tmp_path / "doc.md"
    doc.write_text(f"# Title\n\nbefore\n\n{heading}\n\nold\n\n## Next\n\nafter\n", "utf-8")
    write_doc(f"{heading}\n\nnew\n", doc)
    assert doc.read_text("utf-8") == (
        f"# Title\n\nbefore\n\n{heading}\n\nnew\n\n## Next\n\nafter\n"
    )
    write_doc(f"{heading}\n\nnewer\n", doc)  # again: the same place
    assert doc.read_text("utf-8").count(heading) == 1
    assert "newer" in doc.read_text("utf-8")
    assert "## Next\n\nafter\n" in doc.read_text("utf-8")
    last = tmp_path / "last.md"
    last.write_text("# Title\n\ntext\n", "utf-8")
    write_doc(f"{heading}\n\nappended\n", last)  # no section yet: appended
    assert last.read_text("utf-8") == f"# Title\n\ntext\n\n{heading}\n\nappended\n"
