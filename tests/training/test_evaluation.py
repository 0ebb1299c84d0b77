"""The evaluation: scoring against the truth, the baseline's J, figures, the card, bad input.

The scoring is checked where its answer is known: an identification that returns the
true process must give J = 1 and zero errors; one with the gain doubled must give a
``|G|`` error of exactly 1 and a gain-margin error of exactly 0.5 (the true loop is the
model's halved); the baseline's J on a flown test must equal an independent time-domain
simulation of its gains (computed here by hand from the segment).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from dnnmrft_cli.errors import NothingUsableError, SpecError
from dnnmrft_cli.identification.class_costs import OUTER_CONSTRAINTS, unit_gain
from dnnmrft_cli.identification.class_table import (
    INNER_LAW,
    LATERAL_LAW,
    ClassEntry,
    ClassGroup,
    ClassTable,
    lowest_cost_class,
)
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.evaluation import (
    TARGETS,
    Evaluation,
    Sample,
    figures,
    figures_by_log_rate,
)
from dnnmrft_cli.training.evaluation_card import merged_card_section, write_card_evaluation
from dnnmrft_cli.training.evaluation_run import evaluate, evaluate_sample
from dnnmrft_cli.training.evaluation_samples import (
    SampleSpec,
    draw_samples,
    true_outer,
)
from dnnmrft_cli.training.flights import as_flown, fly
from dnnmrft_cli.training.joint_cost import mrft_frequency, normalised, optimal_tuning
from dnnmrft_cli.training.model_card import EVALUATION_END, EVALUATION_START
from dnnmrft_cli.tuning.cascade import INNER_CONSTRAINTS
from dnnmrft_cli.tuning.results import margins, tune

from .test_baseline import simulated_ise

BETA = -0.73
SEED = 9


def _entry(index: int, process: InnerProcess | LateralProcess, model: Any) -> ClassEntry:
    omega = mrft_frequency(model, BETA)
    gains = optimal_tuning(model).gains
    return ClassEntry(index, process, omega, 2 * math.pi / omega, 1.0, {"pd": gains})


@pytest.fixture(scope="module")
def tables() -> tuple[ClassTable, ClassTable]:
    """Hand-made tables: three inner classes, and two lateral classes per inner class."""
    inner_points = [(0.03, 0.3, 0.001), (0.1, 0.8, 0.005), (0.25, 1.8, 0.02)]
    inner_entries = []
    for i, (a, b, tau) in enumerate(inner_points):
        unit = normalised(InnerProcess(K=1.0, T_prop=a, T1=b, tau=tau), BETA)
        inner_entries.append(_entry(i, unit, unit))
    inner = ClassGroup(None, BETA, None, tuple(inner_entries), np.ones((3, 3)))
    groups = []
    for k, entry in enumerate(inner_entries):
        assert isinstance(entry.process, InnerProcess)
        gains = entry.gains["pd"]
        lateral_entries = []
        for j, (t2, tau) in enumerate([(0.4, 0.002), (3.0, 0.08)]):
            cascade = normalised(
                LateralCascade(entry.process, gains, LateralProcess(K=1.0, T2=t2, tau=tau)), BETA
            )
            entry_j = _entry(2 * k + j, cascade.outer, cascade)
            pd = entry_j.gains["pd"]
            # A PID stored as a table needs one (the evaluation judges the PD only).
            pid = PidGains(kp=pd.kp, ki=0.01 * pd.kp, kd=pd.kd)
            lateral_entries.append(replace(entry_j, gains={"pd": pd, "pid": pid}))
        groups.append(ClassGroup(k, BETA, gains, tuple(lateral_entries), np.ones((2, 2))))
    return (
        ClassTable("inner", 1.1, INNER_LAW, (inner,)),
        ClassTable("lateral", 1.1, LATERAL_LAW, tuple(groups)),
    )


class Oracle:
    """An identifier that returns the truth, or the truth with its gain times ``factor``.

    The truth is the loop as flown (the process with the hold of the controller that flew
    the test), what the evaluation scores against. ``factor`` applies to the inner loop,
    ``lateral_factor`` to the lateral one.
    """

    def __init__(
        self,
        spec: SampleSpec,
        tables: tuple[ClassTable, ClassTable],
        factor: float = 1.0,
        lateral_factor: float = 1.0,
    ):
        self.spec, self.tables = spec, tables
        self.factor, self.lateral_factor = factor, lateral_factor

    def __call__(self, segment: Any, loop: str, inner: Any, log_hz: float, test_hz: float) -> Any:
        spec = self.spec
        if loop == "roll":
            # What an identification that keeps the test's hold in the delay returns.
            flown = as_flown(spec.inner, spec.inner_conditions.controller_hz)
            process = replace(flown, K=float(flown.K) * self.factor)
            group = self.tables[0].groups[0]
            class_id = lowest_cost_class(flown, group, INNER_CONSTRAINTS)
            tuning = tune("roll", process)
        else:
            assert inner is not None
            assert spec.outer_conditions is not None
            outer = true_outer(spec)
            process = replace(outer, K=float(outer.K) * self.lateral_factor)
            # The inner gains the lateral test flew are the tuning the evaluation passes.
            cascade = as_flown(
                LateralCascade(spec.inner, inner.tuning.gains, outer),
                spec.outer_conditions.controller_hz,
            )
            group = self.tables[1].group(inner.class_id)
            class_id = lowest_cost_class(cascade, group, OUTER_CONSTRAINTS)
            tuning = tune("y", process, inner=inner.process)
        return SimpleNamespace(process=process, class_id=class_id, tuning=tuning, in_domain=True)


def _refuse(segment: Any, loop: str, inner: Any, log_hz: float, test_hz: float) -> Any:
    msg = "refused"
    raise NothingUsableError(msg)


def _first_read_back(
    domain: str, tables: tuple[ClassTable, ClassTable], derivative: str = "measured"
) -> tuple[SampleSpec, Sample]:
    """The first sample read back whose scored loop has the ``derivative`` form."""
    for spec in draw_samples(domain, 40, SEED, BETA):  # type: ignore[arg-type]
        scored = spec.outer_controller or spec.inner_controller
        if scored.derivative != derivative:
            continue
        sample = evaluate_sample(spec, Oracle(spec, tables), tables)
        if sample.read_back and sample.identified:
            return spec, sample
    pytest.fail("no test was read back")


@pytest.mark.slow
@pytest.mark.parametrize("derivative", ["measured", "difference"])
def test_a_perfect_inner_identification_gives_j_one_and_the_sampled_truth(tables, derivative):
    spec, sample = _first_read_back("inner", tables, derivative)
    controller = spec.inner_controller
    assert controller.rate_hz == spec.inner_conditions.controller_hz
    assert controller.derivative == derivative
    # The model is the truth (the test's hold taken off the delay the oracle returns), so
    # the nominal gains are the optimum's on the true loop as flown: J = 1.
    assert sample.j == pytest.approx(1.0, rel=1e-9)
    assert sample.magnitude_error == pytest.approx(0.0, abs=1e-12)
    assert sample.phase_margin_error_deg == pytest.approx(0.0, abs=1e-6)
    assert sample.gain_margin_error == pytest.approx(0.0, abs=1e-6)
    assert sample.class_correct is True
    assert sample.phase_margin_deg == pytest.approx(20.0, abs=0.1)  # tune's floor
    default, nominal = sample.requests
    assert default.gains
    assert nominal.gains
    # The truth is the true process flown by the drawn controller: tune's and margins'
    # own computation of it, not the continuous loop.
    tuning = tune("roll", spec.inner, controller=controller)
    expected = margins("roll", spec.inner, tuning.gains, controller=controller).margins
    continuous = margins("roll", spec.inner, tuning.gains).margins
    assert nominal.true_gm == pytest.approx(expected.gain_margin, rel=1e-6)
    assert nominal.true_pm == pytest.approx(expected.phase_margin_deg, abs=1e-6)
    assert abs(continuous.gain_margin / expected.gain_margin - 1) > 0.02
    assert nominal.meets(0.99)
    assert nominal.errors() == pytest.approx((0.0, 0.0), abs=1e-6)


@pytest.mark.slow
def test_the_tests_own_floor_goes_beside_the_nominal_gain_margin_error(tables):
    spec, _ = _first_read_back("inner", tables)
    seen = []

    def floor(sample: Any, segment: Any, found: Any, gains: PidGains) -> float:
        seen.append(gains)
        return 0.25

    sample = evaluate_sample(spec, Oracle(spec, tables), tables, floor)
    default, nominal = sample.requests
    assert nominal.floor_gm == 0.25
    assert math.isnan(default.floor_gm)
    # Called once, with the nominal gains (the truth's optimum: the oracle's model is it).
    expected = tune("roll", spec.inner, controller=spec.inner_controller).gains
    assert len(seen) == 1
    assert seen[0].kp == pytest.approx(expected.kp, rel=1e-6)
    assert seen[0].kd == pytest.approx(expected.kd, rel=1e-6)


@pytest.mark.slow
def test_an_inner_identification_with_twice_the_gain_is_scored_as_wrong(tables):
    spec, _ = _first_read_back("inner", tables)
    sample = evaluate_sample(spec, Oracle(spec, tables, factor=2.0), tables)
    assert sample.magnitude_error == pytest.approx(1.0, abs=1e-9)
    # The true loop is the predicted one halved: its gain margin is twice the predicted.
    assert sample.gain_margin_error == pytest.approx(0.5, abs=1e-6)
    assert sample.j > 1.05
    assert sample.phase_margin_error_deg > 1.0


@pytest.mark.slow
def test_a_perfect_lateral_identification_gives_j_one_and_the_sampled_truth(tables):
    spec, sample = _first_read_back("lateral", tables, "difference")
    inner_controller, outer_controller = spec.inner_controller, spec.outer_controller
    assert outer_controller is not None
    assert spec.outer_conditions is not None
    assert spec.outer_conditions.controller_hz == inner_controller.rate_hz
    ratio = (inner_controller.rate_hz or 0.0) / (outer_controller.rate_hz or 1.0)
    assert ratio == pytest.approx(round(ratio), rel=1e-12)
    assert sample.j == pytest.approx(1.0, rel=1e-6)
    assert sample.magnitude_error == pytest.approx(0.0, abs=1e-9)
    assert sample.phase_margin_error_deg == pytest.approx(0.0, abs=1e-6)
    assert sample.gain_margin_error == pytest.approx(0.0, abs=1e-6)
    assert sample.class_correct is True
    # Each request on the true cascade as both controllers fly it: margins' own answer.
    outer = true_outer(spec)
    inner_gains = tune("roll", spec.inner, controller=inner_controller).gains
    for score, structure in zip(sample.requests, ("pd-pd", "pd-pid"), strict=True):
        tuning = tune(
            "y", outer, inner=spec.inner, structure=structure, gm=1.5,
            controller=outer_controller, inner_controller=inner_controller,
        )  # fmt: skip
        expected = margins(
            "y", outer, tuning.gains, inner=spec.inner, inner_gains=inner_gains,
            controller=outer_controller, inner_controller=inner_controller,
        ).margins  # fmt: skip
        assert score.true_gm == pytest.approx(expected.gain_margin, rel=1e-6)
        assert score.true_pm == pytest.approx(expected.phase_margin_deg, abs=1e-5)
        assert score.j == pytest.approx(1.0, rel=1e-6)
        assert score.meets()  # the tuner's 1.5, to its tolerance


@pytest.mark.slow
def test_a_wrong_lateral_gain_is_scored_as_wrong(tables):
    spec, _ = _first_read_back("lateral", tables)
    sample = evaluate_sample(spec, Oracle(spec, tables, lateral_factor=2.0), tables)
    assert sample.magnitude_error == pytest.approx(1.0, abs=1e-9)
    assert sample.gain_margin_error == pytest.approx(0.5, abs=1e-6)
    assert sample.j > 1.05


def sampled_ise(
    process: InnerProcess, gains: PidGains, controller: DigitalController, end: float = 25.0
) -> float:
    """``T sum e[k]^2`` of a unit step on the loop a digital PD flies, stepped in time.

    An oracle independent of the frequency-domain ISE: the controller samples the output
    (and, for a measured derivative, its rate) at ``k T``, sends ``u[k] = kp (1 - y[k]) -
    kd D[k]`` and holds it; the process ``K e^(-tau s) / (s (T_prop s + 1)(T1 s + 1))``
    is integrated exactly between the instants its delayed input changes (``tau = d T +
    f``: ``u[k - d - 1]`` until ``k T + f``, then ``u[k - d]``).
    """
    from scipy.linalg import expm

    k, a, b, tau = float(process.K), float(process.T_prop), float(process.T1), float(process.tau)
    system = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0 / (a * b), -(a + b) / (a * b)]])
    forcing = np.array([0.0, 0.0, k / (a * b)])

    def flow(h: float) -> tuple[np.ndarray, np.ndarray]:
        block = np.zeros((4, 4))
        block[:3, :3] = system * h
        block[:3, 3] = forcing * h
        exact = expm(block)
        return exact[:3, :3], exact[:3, 3]

    period = controller.period_s
    whole = math.floor(tau / period)
    frac = tau - whole * period
    first, second = flow(frac), flow(period - frac)
    sent = [0.0] * (whole + 1)  # u[k - d - 1], ..., u[k - 1]
    x = np.zeros(3)
    previous = 0.0
    total = 0.0
    for _ in range(round(end / period)):
        y = x[0]
        total += (1.0 - y) ** 2 * period
        rate = x[1] if controller.derivative == "measured" else (y - previous) / period
        previous = y
        sent.append(gains.kp * (1.0 - y) - gains.kd * rate)
        x = first[0] @ x + first[1] * sent[0]
        x = second[0] @ x + second[1] * sent[1]
        sent.pop(0)
    return total


@pytest.mark.slow
@pytest.mark.parametrize("parity", [0, 1])
def test_the_baseline_j_equals_an_independent_simulation(tables, parity):
    spec = next(
        s for s in draw_samples("inner", 8, SEED, BETA)
        if float(s.inner.T1) < 1.2 and s.index % 2 == parity
    )  # fmt: skip
    controller = spec.inner_controller
    assert controller.derivative == ("measured", "difference")[parity]
    sample = evaluate_sample(spec, _refuse, tables)
    assert sample.read_back
    assert not sample.identified
    assert sample.j == math.inf  # no gains: counted as the worst
    # The same test flown here, read by the describing function and the rule by hand.
    true = spec.inner
    gain = float(true.K) / float(unit_gain(true, BETA).K)
    segment = fly(
        true, spec.inner_conditions, spec.inner_seed, loop="roll", h=spec.inner_h, gain=gain
    )[0]
    assert segment is not None
    magnitude = math.pi * segment.amplitude / (4 * segment.h)
    kp = 0.3849 / magnitude
    gains = PidGains(kp=kp, kd=kp * 0.3817 * segment.period_s)
    nominal = simulated_ise(true, gains) / simulated_ise(true, tune("roll", true).gains)
    assert sample.j_baseline_nominal == pytest.approx(nominal, rel=5e-3)
    # Scored on the true process as the drawn digital controller flies it.
    optimum = tune("roll", true, controller=controller).gains
    expected = sampled_ise(true, gains, controller) / sampled_ise(true, optimum, controller)
    # Both are exact up to the simulation's 25 s; the half-sample delay of earlier
    # versions was off by up to 1.6 % on a difference derivative.
    assert sample.j_baseline == pytest.approx(expected, rel=1e-4)
    omega = 2 * math.pi / segment.period_s
    g_true = abs(complex(true.frequency_response(np.array([omega]))[0]))
    assert sample.magnitude_error_baseline == pytest.approx(abs(magnitude / g_true - 1), rel=1e-9)


def test_fly_scales_the_cycle_by_the_given_gain():
    process = InnerProcess(K=1.0, T_prop=0.08, T1=0.6, tau=0.004)
    from dnnmrft_cli.training.flights import Conditions

    conditions = Conditions(BETA, 5, 500.0, 250.0, bias=0.2, loop_noise=0.001, log_noise=0.02)
    one = fly(process, conditions, 3, h=0.5)[0]
    many = fly(process, conditions, 3, h=0.5, gain=37.0)[0]
    assert one is not None
    assert many is not None
    assert many.amplitude == pytest.approx(37.0 * one.amplitude, rel=1e-9)
    assert many.period_s == pytest.approx(one.period_s, rel=1e-12)
    assert many.h == pytest.approx(one.h, rel=1e-12)


def _sample(
    index: int, j: float, base: float, *, read_back: bool = True, correct: bool = True
) -> Sample:
    return Sample(
        index, read_back, identified=math.isfinite(j), j=j, j_baseline=base,
        magnitude_error=0.01 * index, magnitude_error_baseline=0.1, class_correct=correct,
        phase_margin_error_deg=0.5, gain_margin_error=0.02, phase_margin_error_baseline_deg=3.0,
        phase_margin_deg=20.0 if math.isfinite(j) else math.nan, phase_margin_baseline_deg=19.0,
        in_domain=index % 2 == 0,
    )  # fmt: skip


def test_figures_are_order_statistics_that_keep_inf_and_skip_lost_tests():
    samples = (
        _sample(0, 1.0, 1.1),
        _sample(1, 1.01, 1.0),
        _sample(2, 1.02, 1.2, correct=False),
        _sample(3, math.inf, 1.05),
        _sample(4, 5.0, 9.0, read_back=False),
    )
    ours = figures(samples, "dnnmrft", 20.0)
    assert (ours.samples, ours.refused, ours.unstable) == (4, 1, 0)
    assert ours.j_median == 1.01  # the 2nd of 4
    assert ours.j_p95 == math.inf
    assert ours.j_worst == math.inf
    assert ours.magnitude_error_median == pytest.approx(0.01)
    assert ours.class_accuracy == 0.75
    assert ours.below_floor == 0.0
    base = figures(samples, "baseline", 20.0)
    assert (base.j_median, base.j_worst, base.refused) == (1.05, 1.2, 0)
    assert math.isnan(base.class_accuracy)
    assert math.isnan(base.gain_margin_error_p95)
    assert base.below_floor == 1.0  # 19 deg < 20 deg


def _evaluation(samples: tuple[Sample, ...]) -> Evaluation:
    inside = tuple(s for s in samples if s.in_domain)
    return Evaluation(
        "inner", len(samples), SEED, "test", len(samples), figures(samples, "dnnmrft", 20.0),
        figures(samples, "baseline", 20.0), figures(inside, "dnnmrft", 20.0),
        figures(inside, "baseline", 20.0), TARGETS, 1.0, 1.0, 1e-4, 0.5, 5e-5, 2.0, samples,
    )  # fmt: skip


def test_checks_pass_fail_and_beat():
    good = _evaluation(tuple(_sample(i, 1.001, 1.1) for i in range(3)))
    checks = {c.figure: c for c in good.checks()}
    assert checks["joint cost J, median"].passed is True
    assert checks["joint cost J, median"].beats_baseline is True
    assert checks["|G(jW0)| error, median"].passed is True
    assert checks["|dGM|/GM, 95th percentile"].beats_baseline is None  # the baseline has none
    bad = _evaluation(tuple(_sample(i, 1.2, 1.1) for i in range(3)))
    checks = {c.figure: c for c in bad.checks()}
    assert checks["joint cost J, 95th percentile"].passed is False
    assert checks["joint cost J, 95th percentile"].beats_baseline is False
    assert good.time_ratio == pytest.approx(1e4)
    assert f'"schema": "{Evaluation.SCHEMA}"' in good.to_json()


def test_the_card_keeps_the_other_domain(tmp_path: Path):
    from dnnmrft_cli.identification.model_files import MANIFEST, sha256

    (tmp_path / "card.md").write_text(
        f"# card\n\n{EVALUATION_START}\n### lateral\n\nold lateral\n{EVALUATION_END}\n",
        encoding="utf-8",
    )
    (tmp_path / "inner_classes.json").write_text("{}", encoding="utf-8")
    write_card_evaluation(tmp_path, _evaluation((_sample(0, 1.0, 1.1),)), "dnnmrft evaluate")
    card = (tmp_path / "card.md").read_text(encoding="utf-8")
    assert card.index("### inner") < card.index("### lateral")
    assert "old lateral" in card
    assert "| joint cost J, median | 1 | 1.1 | <= 1.02 PASS |" in card
    import json

    manifest = json.loads((tmp_path / MANIFEST).read_text(encoding="utf-8"))
    assert manifest["files"]["card.md"] == sha256(card.encode("utf-8"))
    again = merged_card_section(card.partition(EVALUATION_START)[2], "### lateral\nnew", "lateral")
    assert "old lateral" not in again
    assert "new" in again


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"processes": 0}, "1 to 5000 processes, got 0"),
        ({"processes": 5001}, "1 to 5000 processes"),
        ({"domain": "yaw"}, "inner or lateral"),
        ({"workers": 0}, "worker processes"),
    ],
)
def test_bad_input_is_one_line_before_any_model_is_read(kwargs, message):
    with pytest.raises(SpecError, match=message):
        evaluate(models=Path("/nonexistent/models"), **kwargs)


@pytest.fixture(scope="module")
def models_folder(tables, tmp_path_factory) -> Path:
    """A working models folder: the hand-made tables, one-layer networks, a card, a manifest."""
    from dnnmrft_cli.identification.features import FEATURE_VERSION, FEATURES
    from dnnmrft_cli.identification.model_files import INNER_TABLE, LATERAL_TABLE, write_manifest
    from dnnmrft_cli.identification.network import write_network
    from dnnmrft_cli.training.class_table_build import write_class_table
    from dnnmrft_cli.training.model_card import CARD

    folder = tmp_path_factory.mktemp("models")
    inner, lateral = tables
    write_class_table(inner, folder / INNER_TABLE)
    write_class_table(lateral, folder / LATERAL_TABLE)
    rng = np.random.default_rng(0)
    for domain, features, classes in (
        ("inner", FEATURES, len(inner.classes)),
        ("lateral", FEATURES + len(inner.classes), len(lateral.classes)),
    ):
        tensors = {
            "input.mean": np.zeros(features),
            "input.std": np.ones(features),
            "layer0.weight": rng.normal(size=(classes, features)),
            "layer0.bias": np.zeros(classes),
        }
        write_network(
            folder / f"{domain}.safetensors",
            tensors,
            {"domain": domain, "feature_version": FEATURE_VERSION},
        )
    (folder / CARD).write_text(
        f"# test card\n\n{EVALUATION_START}\nnot yet\n{EVALUATION_END}\n", encoding="utf-8"
    )
    write_manifest(folder)
    return folder


@pytest.mark.slow
def test_the_command_evaluates_prints_json_and_writes_the_card(models_folder):
    import json

    from dnnmrft_cli.identification.model_files import Models
    from tests.cli.test_cli import run_in_process

    result = run_in_process(
        "evaluate", "--processes", "2", "--workers", "1", "--models", models_folder,
        "--json", "--write-card",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    data = json.loads(result.stdout)
    assert data["schema"] == Evaluation.SCHEMA
    assert data["processes"] == 2
    assert 0 <= data["read_back"] <= 2
    assert set(data["dnnmrft"]) >= {"j_median", "j_p95", "j_worst", "class_accuracy"}
    names = [r["name"] for r in data["requests"]]
    assert names == (["roll PM >= 20 deg", "roll --nominal"] if data["read_back"] else [])
    card = (models_folder / "card.md").read_text(encoding="utf-8")
    assert "### inner" in card
    if data["read_back"]:
        assert "| request | figure | DNN-MRFT | target |" in card
        assert "| roll --nominal | J (same constraint), median |" in card
    assert "not yet" not in card
    Models.load(models_folder)  # the manifest was refreshed: every file checks


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--processes", "0"], 2, "--processes takes 1 to 5000, got 0"),
        (["--processes", "6000"], 2, "--processes takes 1 to 5000"),
        (["--loop", "x"], 2, "--loop takes inner or lateral"),
        (["--models", "/nonexistent/models"], 5, "manifest.json"),
    ],
)
def test_the_command_refuses_bad_input_in_one_line(args, code, message):
    from tests.cli.test_cli import run_in_process

    result = run_in_process("evaluate", *args)
    assert result.returncode == code
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert message in lines[0]


def test_figures_by_log_rate_split_the_samples_by_their_log():
    samples = tuple(
        replace(_sample(i, 1.0 + i / 100, 1.1), log_hz=125.0 if i < 2 else 1000.0) for i in range(5)
    )
    rows = figures_by_log_rate(_evaluation(samples), "dnnmrft")
    assert [rate for rate, _ in rows] == [125.0, 1000.0]
    assert [f.samples for _, f in rows] == [2, 3]
    assert rows[0][1].j_median == 1.0  # the 1st of 2
    assert rows[1][1].j_worst == pytest.approx(1.04)


@pytest.mark.slow
def test_a_noise_free_evaluation_flies_the_same_tests_without_noise(models_folder):
    """``noise_free`` keeps each sample's process, bias and rates and drops its noise: the
    baseline (no network) then scores the same processes, with its |G| error changed only
    by the noise."""
    noisy = evaluate("inner", 3, models=models_folder, workers=1)
    quiet = evaluate("inner", 3, models=models_folder, workers=1, noise_free=True)
    assert quiet.noise_free
    assert not noisy.noise_free
    assert quiet.read_back == noisy.read_back == 3
    assert [s.log_hz for s in quiet.samples] == [s.log_hz for s in noisy.samples]
    assert quiet.baseline.magnitude_error_median != noisy.baseline.magnitude_error_median
