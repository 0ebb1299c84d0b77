"""What is written comes back: ``Type.from_dict(r.to_dict()).to_dict() == r.to_dict()``.

For every result type the package writes (command output, workspace files, model files),
over objects drawn from the type hints themselves (NaN and +-inf floats included) and
over results of the real functions; and a malformed file (a wrong type deep inside, a
missing field, another schema or an older version) is one ``ResultFormatError`` that
names the file and the field or the version.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import importlib
import json
import math
import pkgutil
import sys
import types
import typing
from collections.abc import Mapping
from pathlib import Path, PurePath
from typing import Any, Literal, TypeVar, Union

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import dnnmrft_cli
import dnnmrft_cli as d
from dnnmrft_cli.errors import DnnMrftError, ResultFormatError, SpecError, WorkspaceError
from dnnmrft_cli.identification.class_table import ClassTable
from dnnmrft_cli.identification.identify import LoopIdentification
from dnnmrft_cli.identification.identify_log import Identification, IdentificationRecord
from dnnmrft_cli.identification.plan import Plan
from dnnmrft_cli.logs.base import Channel
from dnnmrft_cli.logs.log_file import LogReference
from dnnmrft_cli.loops import LOOPS, find_loop
from dnnmrft_cli.mrft.inspection import Inspection, inspect_log
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import CONTINUOUS, DigitalController
from dnnmrft_cli.plant.model_set import ModelSet
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.report.html import HtmlReport
from dnnmrft_cli.report.rrd import RrdReport
from dnnmrft_cli.serialise import INFINITY, NEG_INFINITY, Result, jsonable
from dnnmrft_cli.sim.replay import Replay, ReplaySeries
from dnnmrft_cli.sim.simulate import SimulationRecord, SimulationResult, simulate
from dnnmrft_cli.training.evaluation import Evaluation
from dnnmrft_cli.training.training_run import TrainingRun
from dnnmrft_cli.tuning.optimal import Constraints
from dnnmrft_cli.tuning.results import Margins, Tuning, WorkspaceTuning
from dnnmrft_cli.workspace import Workspace

MODELS = Path(__file__).resolve().parents[1] / "models"
SAMPLES = Path(__file__).resolve().parents[1] / "samples" / "flights"
QDRONE_ROLL = InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009)
QDRONE_Y = LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)

# --------------------------------------------------------------------------- strategies

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _in(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


def _process(cls: type[InnerProcess | LateralProcess]) -> st.SearchStrategy[Any]:
    names = [f.name for f in dataclasses.fields(cls)]
    return st.builds(cls, **{n: _in(*cls.PHYSICAL[n]) for n in names})


@st.composite
def _constraints(draw: st.DrawFn) -> Constraints:
    lo = draw(_in(0.5, 40.0))
    hi = draw(_in(lo + 1.0, 90.0))
    b_lo = draw(_in(-0.99, 0.0))
    b_hi = draw(_in(b_lo + 0.01, 0.99))
    gm = draw(st.none() | _in(1.01, 19.0))
    pm = draw(st.none() | _in(0.1, hi - 0.1))
    return Constraints((lo, hi), gm, (b_lo, b_hi), pm)


def _channel() -> st.SearchStrategy[Channel]:
    times = hnp.arrays(float, st.integers(0, 5), elements=_in(-1e3, 1e3)).map(np.sort)
    return times.flatmap(
        lambda t: st.builds(
            Channel, st.text(max_size=4), st.text(max_size=4), st.just(t),
            hnp.arrays(float, t.shape, elements=FLOATS),
        )
    )  # fmt: skip


@st.composite
def _record(draw: st.DrawFn) -> IdentificationRecord:
    """A workspace record: a loop's name with a process of its kind, identified or not."""
    loop = draw(st.sampled_from(LOOPS))
    process = draw(OVERRIDES[LateralProcess if loop.is_lateral else InnerProcess])
    log = draw(st.none() | strategy(LogReference))
    source, profile = draw(st.text(max_size=6)), draw(st.none() | st.text(max_size=6))
    if draw(st.booleans()):
        entry = draw(strategy(LoopIdentification))
        entry = dataclasses.replace(entry, loop=loop.name, process=process)
        return IdentificationRecord.of(entry, log, source, profile)
    class_id = draw(st.none() | st.integers(0, 500))
    return IdentificationRecord(loop.name, process, class_id, loop.inner, log, source, profile)


#: Classes whose constructor checks its values: drawn within their ranges.
OVERRIDES: dict[Any, st.SearchStrategy[Any]] = {
    Channel: _channel(),
    PidGains: st.builds(PidGains, _in(0, 1e9), _in(0, 1e9), _in(0, 1e9)),
    DigitalController: st.one_of(
        st.just(CONTINUOUS),
        st.builds(
            DigitalController,
            _in(1.0, 1e5),
            st.sampled_from(["measured", "difference"]),
            st.none() | _in(1.0, 1e5),
        ),
    ),
    InnerProcess: _process(InnerProcess),
    LateralProcess: _process(LateralProcess),
    Constraints: _constraints(),
}
OVERRIDES[IdentificationRecord] = _record()


@st.composite
def _model_set(draw: st.DrawFn) -> ModelSet:
    """A set around a drawn process: a finite lower-triangular ``W``, a positive factor."""
    process = draw(OVERRIDES[draw(st.sampled_from([InnerProcess, LateralProcess]))])
    inner = isinstance(process, InnerProcess)
    names = ("K", "T_prop", "T1", "tau") if inner else ("K", "T2", "tau")
    w = np.tril(draw(hnp.arrays(float, (len(names), len(names)), elements=_in(-10, 10))))
    return ModelSet(process, names, tuple(map(tuple, w)), draw(FLOATS), draw(FLOATS),
                    draw(_in(0.01, 10)))  # fmt: skip


OVERRIDES[ModelSet] = _model_set()


@st.composite
def _replay_series(draw: st.DrawFn) -> ReplaySeries:
    """Series of one length: ``n`` finite times, ``(n, 3)`` rows of any floats."""
    n = draw(st.integers(0, 4))
    t = draw(hnp.arrays(float, n, elements=_in(-1e6, 1e6)))
    rows = [draw(hnp.arrays(float, (n, 3), elements=FLOATS)) for _ in range(5)]
    return ReplaySeries(t, *rows)


OVERRIDES[ReplaySeries] = _replay_series()
#: Fields whose class checks them: drawn within their ranges.
FIELD_OVERRIDES: dict[Any, dict[str, st.SearchStrategy[Any]]] = {
    Replay: {"plane_axes": st.permutations([0, 1, 2]).map(lambda p: (p[0], p[1]))},
}


@functools.cache
def strategy(tp: Any) -> st.SearchStrategy[Any]:  # noqa: C901, PLR0911, PLR0912
    """Values of the type hint ``tp``: every float may be NaN or +-inf."""
    if tp in OVERRIDES:
        return OVERRIDES[tp]
    if tp is Any or tp is object:
        return st.none() | st.integers(-5, 5) | st.text(max_size=4)
    if isinstance(tp, TypeVar):
        bound = tp.__bound__ or (Union[tp.__constraints__] if tp.__constraints__ else Any)  # noqa: UP007
        return strategy(bound)
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (Union, types.UnionType):
        return st.one_of([strategy(a) for a in args])
    if origin is Literal:
        return st.sampled_from(args)
    if origin is np.ndarray:
        scalar = typing.get_args(args[1])[0] if len(args) == 2 else np.float64
        dtype = np.dtype(scalar) if scalar is not typing.Any else np.dtype(float)
        elements = FLOATS if dtype.kind == "f" else None
        return hnp.arrays(
            dtype, hnp.array_shapes(min_dims=1, max_dims=2, max_side=3), elements=elements
        )
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return st.lists(strategy(args[0]), max_size=3).map(tuple)
        return st.tuples(*(strategy(a) for a in args))
    if origin in (list, typing.Sequence, __import__("collections").abc.Sequence):
        return st.lists(strategy(args[0]), max_size=3)
    if isinstance(origin, type) and issubclass(origin, Mapping):
        return st.dictionaries(st.text(max_size=4), strategy(args[1]), max_size=3)
    if isinstance(origin, type) and dataclasses.is_dataclass(origin):
        return strategy(origin)
    if tp is type(None):
        return st.none()
    if tp is bool:
        return st.booleans()
    if tp is int:
        return st.integers(-(2**40), 2**40)
    if tp is float:
        return FLOATS
    if tp is str:
        return st.text(max_size=6) | st.sampled_from([INFINITY, NEG_INFINITY, "NaN"])
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        return st.sampled_from(list(tp))
    if isinstance(tp, type) and issubclass(tp, PurePath):
        return st.text(min_size=1, max_size=6).map(tp)
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        fields = {
            f.name: st.deferred(lambda h=hints[f.name]: strategy(h))
            for f in dataclasses.fields(tp)
            if f.init
        }
        if "process" in fields and "loop" in fields:  # a loop's process is of its class
            fields["loop"] = st.text(max_size=6).filter(lambda t: find_loop(t) is None)
        fields.update(FIELD_OVERRIDES.get(tp, {}))
        return st.builds(tp, **fields)
    msg = f"no strategy for {tp!r}"
    raise TypeError(msg)


def roundtrip(result: Result) -> None:
    """The result's dict reads back to an object that writes the same dict (and JSON)."""
    written = result.to_dict()
    text = json.dumps(written, allow_nan=False)  # strict JSON: no NaN/Infinity literals
    again = type(result).from_dict(json.loads(text), where="test.json")
    assert type(again) is type(result)
    assert again.to_dict() == written  # NaN is None and +-inf a string: == is NaN-aware


#: A result has many fields: its smallest example is large by nature.
LARGE = [HealthCheck.large_base_example, HealthCheck.data_too_large, HealthCheck.too_slow]

#: Every result type the package writes at the top of a file or a command's output
#: (the workspace's files, each command's ``--json``), drawn from its type hints.
WRITTEN = [
    Tuning, Margins, WorkspaceTuning, Identification, LoopIdentification,
    IdentificationRecord, Replay, Inspection, SimulationRecord, Plan, TrainingRun,
    Evaluation, HtmlReport, RrdReport,
]  # fmt: skip
#: Written types whose objects cannot be drawn from their hints, read back from real
#: ones below: the class tables (ranges checked by their own reader), a simulation (its
#: flight's samples are not written: it reads back as its SimulationRecord).
WRITTEN_REAL = [ClassTable, SimulationResult]


@pytest.mark.parametrize("cls", WRITTEN, ids=lambda c: c.__name__)
@settings(max_examples=30, suppress_health_check=LARGE)
@given(data=st.data())
def test_every_written_result_reads_back(cls: type[Result], data: st.DataObject) -> None:
    roundtrip(data.draw(strategy(cls)))


def _subclasses(cls: type) -> set[type]:
    return {c for s in cls.__subclasses__() for c in (s, *_subclasses(s))}


def test_every_result_with_a_schema_is_covered() -> None:
    """A result class with a SCHEMA is written: it must be in one of the lists above."""
    for module in pkgutil.walk_packages(dnnmrft_cli.__path__, "dnnmrft_cli."):
        if not module.name.endswith("__main__"):
            importlib.import_module(module.name)
    schemas = {
        c for c in _subclasses(Result)
        if c.SCHEMA is not None and c.__module__.startswith("dnnmrft_cli.")
        and getattr(sys.modules[c.__module__], c.__qualname__, None) is c
    }  # the package's own, by their module's names (tests and doctests define others)
    private = {c for c in schemas if c.__name__.startswith("_")}  # parts of a record
    assert schemas - private - {*WRITTEN, *WRITTEN_REAL} == set()


@settings(max_examples=20, suppress_health_check=LARGE)
@given(replay=strategy(Replay), series=strategy(ReplaySeries))
def test_a_stored_replay_keeps_its_series(replay: Replay, series: ReplaySeries) -> None:
    """The workspace's replay.json holds the series (``to_dict(series=True)``)."""
    stored = dataclasses.replace(replay, series=series).to_dict(series=True)
    back = Replay.from_dict(json.loads(json.dumps(stored, allow_nan=False)))
    assert back.series is not None
    assert back.to_dict(series=True) == stored
    assert Replay.from_dict(replay.to_dict()).series is None  # not written: absent


# --------------------------------------------------------------------------- real results


def test_the_issue_check() -> None:
    t = d.tune("roll", d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009))
    assert type(t).from_dict(t.to_dict()).to_json() == t.to_json()


def test_a_lateral_tuning_with_its_tradeoff_reads_back() -> None:
    t = d.tune("y", QDRONE_Y, inner=QDRONE_ROLL, tradeoff=[1.5, 2.0])
    back = Tuning.from_dict(t.to_dict())
    assert back.to_json() == t.to_json()
    assert isinstance(back.process, LateralProcess)
    assert isinstance(back.inner, Tuning)
    assert isinstance(back.inner.process, InnerProcess)
    assert back.gains == t.gains
    assert back.tradeoff is not None
    assert t.tradeoff is not None
    np.testing.assert_array_equal(back.tradeoff.gain_margin, t.tradeoff.gain_margin)
    assert back.tradeoff.unconstrained is None  # not written (documented)


def test_an_infinite_margin_stays_infinite_and_nan_stays_nan() -> None:
    """A P controller on an integrator with no phase crossover: GM = +inf, not NaN."""
    m = d.margins("roll", QDRONE_ROLL, PidGains(0.01))
    written = m.to_dict()
    infinite = {k for k, v in written["margins"].items() if v == INFINITY}
    assert m.margins.lower_gain_margin != m.margins.lower_gain_margin or infinite
    back = Margins.from_dict(written)
    for name in ("gain_margin", "phase_margin_deg", "delay_margin_s", "lower_gain_margin"):
        a, b = getattr(m.margins, name), getattr(back.margins, name)
        assert (math.isnan(a) and math.isnan(b)) or a == b, name


@pytest.mark.parametrize("name", ["inner_classes.json", "lateral_classes.json"])
def test_the_shipped_class_tables_read_back(name: str) -> None:
    data = json.loads((MODELS / name).read_text())
    table = ClassTable.from_dict(data, where=name)
    assert table.to_dict() == data
    data["law"]["confirm_samples"] = "five"
    with pytest.raises(ResultFormatError, match=rf"^{name}: "):
        ClassTable.from_dict(data, where=name)


@pytest.mark.slow
def test_a_simulation_reads_back_as_its_record() -> None:
    result = simulate("hover", duration_s=3.0)
    back = type(result).from_dict(json.loads(result.to_json()), where="sim.json")
    assert isinstance(back, SimulationRecord)
    assert back.to_json() == result.to_json()
    assert back.gains == result.gains
    assert back.status == result.status


def test_an_inspection_of_a_sample_log_reads_back() -> None:
    inspection = inspect_log(SAMPLES / "qdrone_mrft.csv")
    assert inspection.segments
    back = Inspection.from_dict(json.loads(inspection.to_json()), where="inspect.json")
    assert back.to_json() == inspection.to_json()
    assert back.channels == ()  # not written: absent (the summaries are kept)
    assert back.loops_checked == inspection.loops_checked
    assert [s.period_s for s in back.segments] == [s.period_s for s in inspection.segments]
    detailed = inspection.to_dict(details=True)
    again = Inspection.from_dict(detailed)
    assert again.segments[0].last_cycle is not None
    np.testing.assert_array_equal(
        again.segments[0].last_cycle.y,
        inspection.segments[0].last_cycle.y,  # type: ignore[union-attr]
    )
    np.testing.assert_array_equal(
        again.segments[0].last_cycle.t,
        inspection.segments[0].last_cycle.t,  # type: ignore[union-attr]
    )


def test_jsonable_tells_nan_from_infinity() -> None:
    assert jsonable([math.nan, math.inf, -math.inf, 1.5]) == [None, INFINITY, NEG_INFINITY, 1.5]
    assert jsonable(np.array([np.inf, np.nan])) == [INFINITY, None]


# --------------------------------------------------------------------------- malformed


def _tuning_dict() -> dict[str, Any]:
    return d.tune("y", QDRONE_Y, inner=QDRONE_ROLL).to_dict()


def test_a_wrong_type_deep_inside_is_named() -> None:
    data = _tuning_dict()
    data["inner"]["margins"]["gain_margin"] = "abc"
    with pytest.raises(ResultFormatError) as err:
        Tuning.from_dict(data, where="dnnmrft_results/tuning/y.json")
    assert str(err.value) == (
        'dnnmrft_results/tuning/y.json: field inner.margins.gain_margin: expected a number, got "abc"'
    )


def test_the_error_is_a_workspace_error_and_a_spec_error() -> None:
    assert issubclass(ResultFormatError, WorkspaceError)
    assert issubclass(ResultFormatError, SpecError)
    assert ResultFormatError.exit_code == 2
    assert "ResultFormatError" in d.errors.__all__


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t: t.pop("gains"), "field gains: missing"),
        (lambda t: t["gains"].update(kp=True), "field gains.kp: expected a number, got true"),
        (lambda t: t["gains"].update(kp=-1.0), "field gains: gain kp must be in [0, 1e+09]"),
        (lambda t: t.update(notes="x"), 'field notes: expected a list, got "x"'),
        (lambda t: t.update(notes=[3]), "field notes[0]: expected a string, got 3"),
        (
            lambda t: t["margins"].update(stable=1),
            "field margins.stable: expected true or false, got 1",
        ),
        (lambda t: t.update(structure=None), "field structure: expected a string, got null"),
        (lambda t: t["process"].update(kind="soiptd"), "field process.T_prop: missing"),
        (lambda t: t["process"].update(T2=[1, [2]]), "field process"),
        (lambda t: t.update(rule=[1]), "field rule: expected an object, got [1]"),
        (lambda t: t["inner"]["process"].pop("tau"), "field inner.process"),
    ],
)
def test_malformed_fields_are_named(change: Any, message: str) -> None:
    data = _tuning_dict()
    change(data)
    with pytest.raises(ResultFormatError) as err:
        Tuning.from_dict(data, where="y.json")
    assert str(err.value).startswith("y.json: ")
    assert message in str(err.value)


def test_a_process_with_a_missing_parameter_is_named() -> None:
    with pytest.raises(ResultFormatError, match=r"^roll.json: field tau: missing$"):
        InnerProcess.from_dict({"kind": "soiptd", "K": 68, "T_prop": 0.06, "T1": 0.25}, "roll.json")
    with pytest.raises(SpecError, match="field T1: expected a number"):
        InnerProcess.from_dict({"K": 68, "T_prop": 0.06, "T1": "x", "tau": 0.001})


def test_the_previous_version_is_read_with_null_as_nan() -> None:
    data = _tuning_dict()
    data["schema"] = Tuning.READS[0]
    data["margins"]["gain_margin"] = None
    back = Tuning.from_dict(data)
    assert math.isnan(back.margins.gain_margin)
    assert back.to_dict()["schema"] == Tuning.SCHEMA


@pytest.mark.parametrize(
    "cls", [Tuning, Margins, WorkspaceTuning, Identification, IdentificationRecord, Evaluation]
)
def test_the_schema_versions_are_raised_and_the_previous_one_read(cls: type[Result]) -> None:
    assert cls.SCHEMA is not None
    name, _, version = cls.SCHEMA.partition("/")
    assert int(version) >= 2
    assert f"{name}/{int(version) - 1}" in cls.READS


def test_another_version_is_refused_with_both_versions_named() -> None:
    data = _tuning_dict()
    data["schema"] = "dnnmrft.tuning/9"
    with pytest.raises(ResultFormatError) as err:
        Tuning.from_dict(data, where="t.json")
    assert str(err.value) == (
        f"t.json: the result is dnnmrft.tuning/9; this version of dnnmrft reads "
        f"{Tuning.SCHEMA}, {Tuning.READS[0]} and {Tuning.READS[1]}"
    )


def test_another_schema_or_none_is_refused() -> None:
    data = _tuning_dict()
    data["schema"] = Replay.SCHEMA
    with pytest.raises(ResultFormatError, match=r"is not that of a Tuning"):
        Tuning.from_dict(data, where="t.json")
    del data["schema"]
    with pytest.raises(
        ResultFormatError, match=r"^t.json: no schema; this version of dnnmrft reads"
    ):
        Tuning.from_dict(data, where="t.json")
    with pytest.raises(ResultFormatError, match=r"^t.json: expected a Tuning object, got \[\]"):
        Tuning.from_dict([], where="t.json")


def test_a_nested_result_of_another_version_is_named() -> None:
    t = d.tune("roll", QDRONE_ROLL)
    data = WorkspaceTuning("ws", (t,)).to_dict()
    data["loops"][0]["schema"] = "dnnmrft.tuning/0"
    with pytest.raises(
        ResultFormatError, match=r"^ws.json: field loops\[0\]: the result is dnnmrft.tuning/0"
    ):
        WorkspaceTuning.from_dict(data, where="ws.json")


def test_a_version_1_workspace_is_read_and_a_malformed_file_named(tmp_path: Path) -> None:
    """Files as version 1 wrote them (the hand-written sample's form) read; bad ones name the file."""
    ws = Workspace(tmp_path)
    ws.identification_folder.mkdir(parents=True)
    path = ws.identification_path("roll")
    old = {"schema": "dnnmrft.identification/1", "loop": "roll", "source": "seed paper"}
    path.write_text(json.dumps({**old, "process": QDRONE_ROLL.to_dict()}))
    assert ws.identification("roll").process == QDRONE_ROLL
    path.write_text(json.dumps({**old, "process": {**QDRONE_ROLL.to_dict(), "T1": "x"}}))
    with pytest.raises(ResultFormatError) as err:
        ws.identification("roll")
    assert (
        str(err.value)
        == f'{path}: field process.T1: expected a number or a list of numbers, got "x"'
    )
    tuning = d.tune("roll", QDRONE_ROLL)
    written = ws.write_tuning(tuning)
    assert json.loads(written.read_text())["schema"] == Tuning.SCHEMA
    assert ws.tuning("roll") == tuning
    written.write_text(json.dumps({**tuning.to_dict(), "schema": "dnnmrft.tuning/4"}))
    with pytest.raises(ResultFormatError, match=r"the result is dnnmrft.tuning/4; this version"):
        ws.tuning("roll")


def test_invalid_json_text_is_a_format_error() -> None:
    with pytest.raises(ResultFormatError, match=r"^t.json: not valid JSON"):
        Tuning.from_json("{", where="t.json")


def test_errors_are_dnnmrft_errors() -> None:
    assert issubclass(ResultFormatError, DnnMrftError)
