"""The package's bottom floor: the loop table, the serialiser, staged writes, exit codes."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dnnmrft_cli import errors, loops
from dnnmrft_cli.serialise import Result, jsonable, to_json
from dnnmrft_cli.staging import file_mode, remove_stale_staging, write_text_atomic


# -- loops --------------------------------------------------------------------------
def test_every_name_and_alias_finds_one_loop():
    keys = [k for loop in loops.LOOPS for k in (loop.name, *loop.aliases)]
    assert len(keys) == len(set(keys))
    for loop in loops.LOOPS:
        for key in (loop.name, *loop.aliases):
            assert loops.find_loop(f" {key.upper()} ") is loop
    assert loops.find_loop("wobble") is None


def test_codes_are_unique_and_contiguous():
    codes = sorted(loop.marker_code for loop in loops.LOOPS)
    assert codes == list(range(1, len(loops.LOOPS) + 1))
    assert len({loop.override_code for loop in loops.LOOPS}) == len(loops.LOOPS)


def test_lateral_loops_act_through_an_inner_loop():
    for loop in loops.LOOPS:
        if loop.is_lateral:
            inner = loops.find_loop(loop.inner or "")
            assert inner is not None
            assert not inner.is_lateral
        else:
            assert loop.inner is None
    assert loops.LATERAL_LOOPS == {"x": "pitch", "y": "roll"}


def test_channels_are_canonical_channels_of_the_profiles():
    from dnnmrft_cli.logs.profiles import CANONICAL_CHANNELS

    for output, command in loops.LOOP_CHANNELS.values():
        assert output in CANONICAL_CHANNELS
        assert command in CANONICAL_CHANNELS


def test_marker_codes_read_from_logs_agree_with_the_table():
    from dnnmrft_cli.logs.fields import loop_code

    for loop in loops.LOOPS:
        assert loop_code(loop.name) == loop.marker_code
        for alias in loop.aliases:
            assert loop_code(alias.encode()) == loop.marker_code
    assert loop_code("none") == 0


def test_loops_imports_nothing_of_the_package_but_its_errors():
    """Beyond what the package root itself loads (its version), loops.py loads its errors."""
    code = (
        "import sys; import dnnmrft_cli; before = set(sys.modules); import dnnmrft_cli.loops; "
        "print(sorted(m for m in set(sys.modules) - before if m.startswith('dnnmrft_cli')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['dnnmrft_cli.errors', 'dnnmrft_cli.loops']"


def test_an_unknown_loop_is_one_error_that_lists_the_loops():
    for loop in loops.LOOPS:
        assert loops.loop_named(f" {loop.name.upper()}") is loop
        for alias in loop.aliases:
            assert loops.loop_named(alias) is loop
    for bad in ("wobble", "", None, 3):
        with pytest.raises(errors.UnknownLoopError) as info:
            loops.loop_named(bad)
        message = str(info.value)
        assert message.startswith("unknown loop ")
        assert message.endswith("; expected one of " + loops.known_loops_text())
        assert "\n" not in message
        assert isinstance(info.value, errors.SpecError)
        assert info.value.exit_code == errors.EXIT_BAD_INPUT
    assert "'wobble'; expected all or one of roll, pitch" in _message("wobble", ("all",))
    for loop in loops.LOOPS:
        for key in (loop.name, *loop.aliases):
            assert key in loops.known_loops_text()


def _message(name: str, also: tuple[str, ...]) -> str:
    with pytest.raises(errors.UnknownLoopError) as info:
        loops.loop_named(name, also=also)
    return str(info.value)


def test_twins_mirror_each_other_on_the_horizontal_axes():
    for loop in loops.LOOPS:
        if loop.twin is None:
            assert loop.name in ("yaw", "altitude")
            continue
        twin = loops.loop_named(loop.twin)
        assert twin.twin == loop.name
        assert (twin.kind, twin.output_unit, twin.command_unit) == (
            loop.kind,
            loop.output_unit,
            loop.command_unit,
        )
        assert (twin.mrft_h, twin.confirm_samples, twin.mrft_s) == (
            loop.mrft_h,
            loop.confirm_samples,
            loop.mrft_s,
        )
        if loop.is_lateral:  # x acts through pitch, y through roll: twins through twins
            assert loops.loop_named(loop.inner).twin == twin.inner


def test_units_and_limits_follow_the_kind_of_command():
    for loop in loops.LOOPS:
        lateral = loop.is_lateral
        assert loop.command_unit == ("m/s^2" if lateral else "normalised command")
        assert loop.output_unit == ("rad" if loop.output in ("roll", "pitch", "yaw") else "m")
        # a relay of h around the trim stays within the command's span (0..1 for a rotor)
        assert 0.0 < loop.mrft_h < loop.command_limit
        assert 0.0 < loop.probe_amplitude < loop.mrft_h
        assert loop.trimmed == (loop.command == "u_thrust")
        assert loop.at_inner_rate == (loop.output in ("roll", "pitch", "yaw"))


def test_firmware_parameter_names_fit_and_differ():
    for style in ("px4_axis", "ardupilot_axis"):
        axes = [getattr(loop, style) for loop in loops.LOOPS]
        assert len(set(axes)) == len(axes)
        for axis in axes:
            # PX4 and ArduPilot parameter names are at most 16 characters
            assert len(f"MRFT_{axis}_BETA") <= 16
            assert axis.isupper()
            assert axis.isalpha()


def test_the_package_root_loads_nothing_heavy():
    code = "import sys; import dnnmrft_cli; print(sorted(m for m in sys.modules if m.startswith(('dnnmrft_cli', 'numpy', 'scipy'))))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['dnnmrft_cli', 'dnnmrft_cli.version']"


# -- errors -------------------------------------------------------------------------
def test_exit_codes_of_the_error_kinds():
    assert errors.DnnMrftError.exit_code == 2
    assert errors.PhysicalRangeError.exit_code == 2
    assert errors.NothingUsableError.exit_code == 3
    assert errors.MissingResultError.exit_code == 4
    assert issubclass(errors.MissingResultError, errors.WorkspaceError)
    assert errors.ModelFileError.exit_code == 5


# -- serialiser ---------------------------------------------------------------------
@dataclass(frozen=True)
class _Inner(Result):
    value: float


@dataclass(frozen=True)
class _Outer(Result):
    SCHEMA = "demo/1"
    name: str
    inner: _Inner
    series: np.ndarray
    hidden: np.ndarray = field(default_factory=lambda: np.zeros(3), metadata={"json": False})


def test_nested_results_arrays_and_hidden_fields():
    obj = _Outer("a", _Inner(float("nan")), np.array([1.0, np.inf, 2.0]))
    assert obj.to_dict() == {
        "schema": "demo/1",
        "name": "a",
        "inner": {"value": None},
        "series": [1.0, "Infinity", 2.0],  # NaN is null, +-inf is named (serialise.py)
    }
    assert json.loads(obj.to_json()) == obj.to_dict()


def test_unknown_types_are_refused():
    with pytest.raises(TypeError, match="cannot serialise a object"):
        jsonable(object())


_leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**60), 2**60),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=5),
)
_trees = st.recursive(
    _leaves,
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.text(max_size=4), children, max_size=4)
    | st.tuples(children, children),
    max_leaves=30,
)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and math.isnan(a):
        return b is None
    if isinstance(a, float) and math.isinf(a):
        return b == ("Infinity" if a > 0 else "-Infinity")
    if isinstance(a, list | tuple):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b and type(a) is type(b)


@given(_trees)
def test_any_tree_becomes_strict_json_with_nan_null_and_inf_named(tree):
    text = to_json(tree)  # allow_nan=False: raises on any NaN/inf left
    assert _same(tree, json.loads(text))


# -- staging ------------------------------------------------------------------------
def test_write_keeps_the_old_file_when_interrupted(tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    write_text_atomic(target, "old")

    def boom(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(KeyboardInterrupt):
        write_text_atomic(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_files_get_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
        assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
        assert file_mode() == 0o640
    finally:
        os.umask(old)


def test_stale_staging_of_dead_runs_is_removed_live_ones_kept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()  # fmt: skip
    stale_file = tmp_path / f".out.bag.{dead}.abc.tmp"
    stale_file.write_text("partial")
    stale_dir = tmp_path / f".out.bag.{dead}.def.tmp"
    stale_dir.mkdir()
    (stale_dir / "out.bag").write_text("partial")
    live = tmp_path / f".out.bag.{os.getpid()}.ghi.tmp"
    live.write_text("in progress")
    other = tmp_path / f".other.bag.{dead}.abc.tmp"
    other.write_text("another output's")
    removed = remove_stale_staging(tmp_path / "out.bag")
    assert sorted(p.name for p in removed) == sorted([stale_file.name, stale_dir.name])
    assert live.exists()
    assert other.exists()
    assert not stale_file.exists()
    assert not stale_dir.exists()


@pytest.mark.parametrize(("umask", "file", "folder"), [(0o022, 0o644, 0o755), (0o002, 0o664, 0o775), (0o077, 0o600, 0o700)])
def test_a_written_folder_takes_the_umask(tmp_path, umask, file, folder):
    from dnnmrft_cli.staging import apply_umask

    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    (bag / "a.db3").write_text("x")
    bag.chmod(0o700)
    (bag / "a.db3").chmod(0o600)
    old = os.umask(umask)
    try:
        apply_umask(bag)
    finally:
        os.umask(old)
    assert bag.stat().st_mode & 0o777 == folder
    assert (bag / "sub").stat().st_mode & 0o777 == folder
    assert (bag / "a.db3").stat().st_mode & 0o777 == file


# -- json_files: the one bounded reader ---------------------------------------------------
class _KindError(errors.WorkspaceError):
    """The caller's own error kind: every refusal comes back as it."""


def _refusal(path, **kwargs) -> str:
    from dnnmrft_cli.json_files import read_json_object

    with pytest.raises(_KindError) as info:
        read_json_object(path, "result file", _KindError, **kwargs)
    message = str(info.value)
    assert "\n" not in message
    assert message.count(str(path)) == 1
    return message


def test_json_reader_bounds_the_file_by_its_size(tmp_path):
    from dnnmrft_cli.json_files import MAX_JSON_BYTES, read_json_object

    path = tmp_path / "r.json"
    path.write_text('{"a": 1}')  # 8 bytes
    assert read_json_object(path, "result file", _KindError, limit=8) == {"a": 1}
    assert _refusal(path, limit=7).endswith("is 8 bytes, more than the 7 read")
    with path.open("wb") as handle:
        handle.truncate(MAX_JSON_BYTES + 1)  # sparse: nothing written, nothing read
    assert f"is {MAX_JSON_BYTES + 1} bytes" in _refusal(path)


def test_json_reader_stops_a_file_that_grows_while_read(tmp_path, monkeypatch):
    from dnnmrft_cli import json_files

    path = tmp_path / "r.json"
    path.write_text('{"a": 12345}')
    real = os.fstat
    monkeypatch.setattr(  # the size as it was before the file grew
        json_files.os, "fstat", lambda fd: os.stat_result((*real(fd)[:6], 0, *real(fd)[7:]))
    )
    assert _refusal(path, limit=8).endswith("grew past 8 bytes while it was read")


def test_json_reader_refuses_what_is_no_regular_file_without_opening_it(tmp_path):
    import threading

    assert _refusal(tmp_path / "missing.json").endswith("does not exist")
    assert _refusal(tmp_path).endswith("is not a regular file")
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer
    found: list[str] = []
    reader = threading.Thread(target=lambda: found.append(_refusal(fifo)), daemon=True)
    reader.start()
    reader.join(timeout=10)
    assert found
    assert found[0].endswith("is not a regular file")


@pytest.mark.parametrize(
    ("content", "ending"),
    [
        (b"\xff\xfe{}", "is not UTF-8 text"),
        (b'{"a": 1,\n "b": }', "is not valid JSON (Expecting value at line 2)"),
        (b"[" * 100_000 + b"]" * 100_000, "is nested too deeply"),
        (b"[1, 2]", "does not hold a JSON object"),
        (b"", "is not valid JSON (Expecting value at line 1)"),
    ],
)
def test_json_reader_refuses_what_is_no_json_object(tmp_path, content, ending):
    path = tmp_path / "r.json"
    path.write_bytes(content)
    assert _refusal(path).endswith(ending)


def test_strict_json_refuses_repeated_keys_and_non_standard_constants(tmp_path):
    from dnnmrft_cli.json_files import json_object, read_json_object

    path = tmp_path / "r.json"
    path.write_text('{"a": NaN, "b": 1, "b": 2}')
    loose = read_json_object(path, "result file", _KindError)
    assert math.isnan(loose["a"])
    assert loose["b"] == 2  # Python's reader: the last one wins
    assert _refusal(path, strict=True).endswith("is not valid JSON (NaN is not JSON)")
    with pytest.raises(_KindError, match=r"^header is not valid JSON \(duplicate key 'b'\)$"):
        json_object(b'{"b": 1, "b": 2}', "header", _KindError, strict=True)
    for constant in ("Infinity", "-Infinity"):
        with pytest.raises(_KindError, match=f"{constant} is not JSON"):
            json_object(f'{{"a": {constant}}}', "header", _KindError, strict=True)
    assert json_object('{"a": "Infinity"}', "header", strict=True) == {"a": "Infinity"}


# -- printable: control characters of a log shown escaped -----------------------------------
def test_printable_escapes_each_kind_of_control_character():
    from dnnmrft_cli.printable import printable

    cases = {
        "\x1b[2J": "\\x1b[2J",  # ESC: an escape sequence
        "\x07": "\\x07",  # BEL
        "\x00\x7f\x9b": "\\x00\\x7f\\x9b",  # NUL, DEL, the C1 CSI
        "\t\n\r": "\\t\\n\\r",
        "a\u202eb": "a\\u202eb",  # right-to-left override
        "\u2066\u2069\u200e\u200f\u061c": "\\u2066\\u2069\\u200e\\u200f\\u061c",  # isolates, marks
        "\u200b\ufeff": "\\u200b\\ufeff",  # zero-width space, BOM
        "\u2028\u2029": "\\u2028\\u2029",  # line and paragraph separators
        "\udcff": "\\udcff",  # a lone surrogate (an undecodable byte)
        "\U000e0001": "\\U000e0001",  # a tag character beyond U+FFFF
        "Höhe 高度 \u00a0 \\x1b": "Höhe 高度 \u00a0 \\x1b",  # kept: letters, NBSP, backslashes
        "": "",
    }
    for text, shown in cases.items():
        assert printable(text) == shown
    assert printable(3.5) == "3.5"


@given(st.text())
def test_printable_leaves_nothing_a_terminal_obeys(text):
    """Independent check: no character of the escaped categories is left, and nothing else
    changes (the escapes removed, what is left is the text without those characters)."""
    import re
    import unicodedata

    from dnnmrft_cli.printable import ESCAPED_CATEGORIES, printable

    shown = printable(text)
    assert not any(unicodedata.category(c) in ESCAPED_CATEGORIES for c in shown)
    shown.encode("utf-8")  # writable to any UTF-8 terminal (a lone surrogate would raise)
    assert printable(shown) == shown
    kept = "".join(c for c in text if unicodedata.category(c) not in ESCAPED_CATEGORIES)
    unescaped = re.sub(r"\\(x[0-9a-f]{2}|u[0-9a-f]{4}|U[0-9a-f]{8}|[tnr])", "", shown)
    if "\\" not in text:
        assert unescaped == kept


# -- the generic reader: a boolean is never a number ------------------------------------------
@dataclass(frozen=True)
class _Typed(Result):
    number: float = 1.0
    count: int = 1
    maybe: float | None = None
    many: tuple[float, ...] = ()
    named: dict[str, float] = field(default_factory=dict)
    keyed: dict[int, float] = field(default_factory=dict)
    series: np.ndarray = field(default_factory=lambda: np.zeros(1))


_FLOAT_FIELDS = [
    ("number", True, "number"),
    ("count", False, "count"),
    ("maybe", True, "maybe"),
    ("many", [1.0, True], "many[1]"),
    ("named", {"a": True}, "named.a"),
    ("keyed", {"1": False}, "keyed.1"),
    ("series", [1.0, True], "series[1]"),
]


@pytest.mark.parametrize(("name", "value", "path"), _FLOAT_FIELDS)
def test_a_boolean_is_never_a_number(name, value, path):
    with pytest.raises(errors.ResultFormatError) as info:
        _Typed.from_dict({name: value}, "f.json")
    assert str(info.value).startswith(f"f.json: field {path}: expected ")
    assert str(info.value).endswith(("got true", "got false"))


@pytest.mark.parametrize("key", ["1_000", " 1", "\u0663", "1.0", "0x1", "9" * 19])
def test_an_integer_key_is_ascii_digits(key):
    with pytest.raises(errors.ResultFormatError, match="expected an integer key"):
        _Typed.from_dict({"keyed": {key: 1.0}}, "f.json")
    assert _Typed.from_dict({"keyed": {"-12": 1.0}}).keyed == {-12: 1.0}


def test_an_integer_beyond_a_float_is_one_error():
    with pytest.raises(errors.ResultFormatError, match="field number: expected a number, got an"):
        _Typed.from_dict({"number": 10**400}, "f.json")


@dataclass(frozen=True)
class _Checked(Result):
    low: float
    high: float

    def __post_init__(self) -> None:
        if self.low > self.high:
            err = errors.SpecError(f"low must not exceed high ({self.low:g} > {self.high:g})")
            err.field = "high"  # type: ignore[attr-defined]
            raise err


def test_an_error_of_the_class_is_named_at_its_field():
    with pytest.raises(errors.ResultFormatError) as info:
        _Checked.from_dict({"low": 2, "high": 1}, "f.json")
    assert str(info.value) == "f.json: field high: low must not exceed high (2 > 1)"
