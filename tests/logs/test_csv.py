from __future__ import annotations

import csv

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.logs import csv_log
from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.fields import loop_code
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import detect_format
from dnnmrft_cli.loops import MARKER_CODES

PROFILE = load_profile("dnnmrft")


def write_csv(path, columns, delimiter=",", time_name="t", time_scale=1.0):
    names = list(columns)
    n = len(next(iter(columns.values())))
    lines = [delimiter.join(time_name if c == "t" else c for c in names)]
    for k in range(n):
        cells = []
        for c in names:
            v = columns[c][k]
            if c == "t":
                v = v * time_scale
            cells.append(v if isinstance(v, str) else repr(float(v)))
        lines.append(delimiter.join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_dnnmrft_csv_round_trip(tmp_path):
    t = np.arange(0, 2, 0.004)
    roll = 0.1 * np.sin(2 * np.pi * t)
    u = np.where(np.sin(2 * np.pi * t) > 0, 0.06, -0.06)
    marker = ["roll" if 0.5 < x < 1.5 else "" for x in t]
    path = write_csv(tmp_path / "log.csv", {"t": t, "roll": roll, "u_roll": u, "mrft": marker})
    data = read_log(str(path), PROFILE)
    assert data.format == "csv"
    assert data.duration_s == pytest.approx(t[-1])
    np.testing.assert_array_equal(data.channels["roll"].values, roll)
    np.testing.assert_allclose(data.channels["u_roll"].t, t, atol=1e-9)
    codes = data.channels["mrft"].values
    assert set(np.unique(codes)) == {0.0, float(MARKER_CODES["roll"])}
    assert data.channels["roll"].rate_hz == pytest.approx(250, rel=1e-6)
    assert "x" in data.missing
    assert data.channels["roll"].source == "roll"


@settings(max_examples=40, deadline=None)
@given(
    values=st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=50),
    delimiter=st.sampled_from([",", ";", "\t", "|"]),
    unit=st.sampled_from([("t", 1.0), ("time_ms", 1e3), ("time_us", 1e6), ("timestamp_ns", 1e9)]),
    rate=st.floats(50, 2000),
)
def test_property_any_series_round_trips(tmp_path_factory, values, delimiter, unit, rate):
    path = tmp_path_factory.mktemp("csv") / "log.txt"
    t = np.arange(len(values)) / rate
    name, scale = unit
    write_csv(path, {"t": t, "pitch": np.array(values)}, delimiter, name, scale)
    data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["pitch"].values, np.array(values))
    np.testing.assert_allclose(data.channels["pitch"].t, t - t[0], atol=2e-9)


def test_format_is_detected_from_content_not_name(tmp_path):
    path = write_csv(tmp_path / "flight.log", {"t": np.arange(3.0), "z": np.arange(3.0)})
    assert detect_format(path) == "csv"
    assert read_log(str(path), PROFILE).channels["z"].samples == 3


@pytest.mark.parametrize("name", ["flight.bag", "flight.mcap", "flight.ULG", "flight.bin"])
def test_a_csv_named_for_a_binary_format_is_refused_with_the_magic_it_lacks(tmp_path, name):
    """The name only refuses: the CSV is read once named .csv (docs/logs.md, Formats)."""
    path = write_csv(tmp_path / name, {"t": np.arange(3.0), "z": np.arange(3.0)})
    with pytest.raises(LogError, match="it does not start with the magic") as info:
        detect_format(path)
    assert "name it .csv" in str(info.value)
    assert read_log(str(path.rename(tmp_path / "flight.csv")), PROFILE).channels["z"].samples == 3


def test_time_options(tmp_path):
    path = write_csv(
        tmp_path / "a.csv", {"t": np.arange(4.0), "z": np.arange(4.0)}, time_name="clock"
    )
    with pytest.raises(LogError, match="no time column"):
        read_log(str(path), PROFILE)
    data = read_log(str(path), PROFILE, time_column="clock", time_unit="ms")
    assert data.duration_s == pytest.approx(0.003)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,z\n", "no data rows"),
        ("t,z\n0,1\n1,2,3\n", "line 3 has 3 fields"),
        ("t,z\n0,1\nx,2\n", "not numeric"),
        ("t,z,z\n0,1,2\n", "line 1 \\(the header\\): repeated column name 'z'"),
        ("t,,z\n0,1,2\n", "line 1 \\(the header\\): column 2 of 3 has no name"),
        ("\nt,z,\n0,1,\n", "line 2 \\(the header\\): column 3 of 3 has no name"),
        ("t,z\r0,1\r1,2,3\r", "line 3 has 3 fields"),
        ("t,z\r\n0,1\r\n1,2,3\r\n", "line 3 has 3 fields"),
        ('t,z\n0,"' + "9" * 140_000 + '"\n', "line 2: field larger than field limit"),
        ("t,z\n0,1\n1,2\n0.5,3\n", "backwards"),
        ("t,z\n0,1\n1,2\n1,3\n", "duplicate timestamp"),
        ("t,z\n0,1\n,2\n", "empty or NaN"),
    ],
)
def test_bad_csv_is_one_clear_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(LogError, match=message) as info:
        read_log(str(path), PROFILE)
    assert "\n" not in str(info.value)


def test_a_nan_cell_in_a_measured_column_is_dropped_with_a_note(tmp_path):
    path = tmp_path / "gap.csv"
    path.write_text("t,z\n0,1\n0.5,nan\n1,3\n")
    data = read_log(str(path), PROFILE)
    note = (
        "channel z (CSV column z): 1 of 3 samples NaN or infinite, the first at t = 0.500 s; "
        "dropped (the channel has gaps there)"
    )
    assert data.notes == [note]
    np.testing.assert_array_equal(data.channels["z"].t, [0.0, 1.0])
    np.testing.assert_array_equal(data.channels["z"].values, [1.0, 3.0])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p: p.write_bytes(b""), "is empty"),
        (lambda p: p.write_bytes(bytes(range(256)) * 4), "unknown log format"),
        (lambda p: p.mkdir(), "not a ROS2 bag"),
    ],
)
def test_unreadable_inputs(tmp_path, make, message):
    path = tmp_path / "thing"
    make(path)
    with pytest.raises(LogError, match=message):
        detect_format(path)
    with pytest.raises(LogError, match="no such file"):
        detect_format(tmp_path / "missing.csv")


# --- bad cells, options and layouts -------------------------------------------------------


def test_a_word_in_a_data_cell_names_line_and_column(tmp_path):
    path = tmp_path / "flipped.csv"
    path.write_text("t,roll,u_roll\n0,0.1,1\n0.01,abc,1\n0.02,0.3,1\n")
    with pytest.raises(LogError, match=r"line 3, column 'roll': 'abc' is not a number") as info:
        read_log(str(path), PROFILE)
    assert "\n" not in str(info.value)


def test_a_text_column_nobody_reads_is_kept_as_text(tmp_path):
    path = tmp_path / "notes.csv"
    path.write_text("t,roll,note\n0,0.1,start\n0.01,0.2,\n0.02,0.3,end\n")
    data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["roll"].values, [0.1, 0.2, 0.3])
    assert {t.name: t.type for t in data.topics} == {"roll": "float", "note": "text"}


@pytest.mark.parametrize("delimiter", ["ab", '"', "\n"])
def test_a_delimiter_of_more_than_one_character_is_refused(tmp_path, delimiter):
    path = write_csv(tmp_path / "a.csv", {"t": np.arange(3.0), "z": np.arange(3.0)})
    with pytest.raises(LogError, match="delimiter must be one character") as info:
        read_log(str(path), PROFILE, delimiter=delimiter)
    assert "\n" not in str(info.value)


def test_quotes_blank_lines_crlf_and_bom(tmp_path):
    path = tmp_path / "excel.csv"
    text = '\ufeff"t";"roll";"mrft"\r\n\r\n0;"0.5";"roll"\r\n   \r\n0.5;0.25;""\r\n'
    path.write_bytes(text.encode("utf-8"))
    data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["roll"].values, [0.5, 0.25])
    np.testing.assert_array_equal(data.channels["mrft"].values, [MARKER_CODES["roll"], 0.0])


def test_numeric_marker_codes(tmp_path):
    path = tmp_path / "codes.csv"
    path.write_text("t,mrft\n0,0\n1,1\n2,4.0\n3,99\n4,\n")
    data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["mrft"].values, [0, 1, 4, 0, 0])


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"t,z\n" + b"0,1\n" * 1200 + b"\xff\xfe,2\n", "line 1202 is not UTF-8 text"),
        (b"t,z\n" + b"1" * 50000, "longer than"),
        (b"\n\n  \n", "no header row"),
        (b"t,z\n0,1\n1,2\n1e300,3\n", "beyond 292 years"),
        (b"t" + b",c" * 5000 + b"\n", "5001 columns; CSV logs of up to 4096 are read"),
    ],
)
def test_unreadable_text(tmp_path, monkeypatch, content, message):
    monkeypatch.setattr(csv_log, "MAX_LINE_BYTES", 20000)
    monkeypatch.setattr(csv_log, "BLOCK_BYTES", 256)
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    with pytest.raises(LogError, match=message) as info:
        read_log(str(path), PROFILE, time_unit="s")
    assert "\n" not in str(info.value)


@settings(max_examples=30, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            st.floats(-1e3, 1e3, allow_nan=False),
            st.one_of(st.just(""), st.sampled_from(["roll", "pitch", " x "])),
        ),
        min_size=1,
        max_size=60,
    ),
    block=st.integers(8, 300),
    blank=st.booleans(),
)
def test_property_blocks_do_not_change_what_is_read(tmp_path_factory, rows, block, blank):
    """Reading in blocks of any size gives the values of Python's csv module, cell by cell."""
    path = tmp_path_factory.mktemp("csv") / "log.csv"
    lines = ["t,z,mrft"] + [f"{k * 0.01!r},{z!r},{m}" for k, (z, m) in enumerate(rows)]
    if blank:
        lines.insert(len(lines) // 2 + 1, "")
    path.write_text("\n".join(lines) + "\n")
    expected = [row for row in csv.reader(lines[1:]) if row]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(csv_log, "BLOCK_BYTES", block)
        data = read_log(str(path), PROFILE)
    np.testing.assert_array_equal(data.channels["z"].values, [float(r[1]) for r in expected])
    codes = [float(loop_code(r[2])) if r[2].strip() else 0.0 for r in expected]
    np.testing.assert_array_equal(data.channels["mrft"].values, codes)


@settings(max_examples=40, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            st.floats(-1e3, 1e3, allow_nan=False),
            st.one_of(st.just(""), st.sampled_from(["roll", "pitch", '"x"'])),
        ),
        min_size=1,
        max_size=40,
    ),
    ends=st.lists(st.sampled_from(["\n", "\r\n", "\r"]), min_size=1, max_size=3),
    block=st.integers(4, 200),
    blank=st.booleans(),
    bad=st.booleans(),
)
def test_property_line_ends_do_not_change_what_is_read(
    tmp_path_factory, rows, ends, block, blank, bad
):
    """Any mix of \\n, \\r\\n and \\r line ends, cut by blocks of any size, reads as \\n.

    The values, and the line an error names, are those of the same file with \\n.
    """
    lines = ["t,z,mrft"] + [f"{k * 0.01!r},{z!r},{m}" for k, (z, m) in enumerate(rows)]
    if bad:
        lines.insert(len(lines) // 2 + 1, "1,2")
    line_ends = [ends[k % len(ends)] for k in range(len(lines))]
    if blank:  # its end is that of the line before: "\r" then "\n" would be one "\r\n"
        at = len(lines) // 2 + 1
        lines.insert(at, "")
        line_ends.insert(at, line_ends[at - 1])
    folder = tmp_path_factory.mktemp("csv")
    lf, mixed = folder / "lf.csv", folder / "mixed.csv"
    lf.write_bytes(("\n".join(lines) + "\n").encode())
    mixed.write_bytes("".join(map(str.__add__, lines, line_ends)).encode())
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(csv_log, "BLOCK_BYTES", block)
        outcomes = []
        for path in (lf, mixed):
            try:
                data = read_log(str(path), PROFILE)
            except LogError as err:
                outcomes.append(str(err).replace(str(path), "LOG").replace(path.name, "LOG"))
            else:
                outcomes.append([data.channels[c].values.tolist() for c in ("z", "mrft")])
    assert outcomes[0] == outcomes[1]
    if bad:
        assert f"line {lines.index('1,2') + 1} has 2 fields" in outcomes[0]
