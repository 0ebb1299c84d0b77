from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.dataflash import DataflashReader
from dnnmrft_cli.logs.extract import _choose, _stream, read_log
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import MAGIC, detect_format, open_log
from tests.conftest import real_log
from tests.logs.binfixtures import df_decoded, write_dataflash
from tests.logs.guard import time_guard

DATAFLASH_MAGIC = MAGIC["dataflash"]

ARDUPILOT = load_profile("ardupilot")
DEG = math.pi / 180


ATT_COLUMNS = ["TimeUS", "DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "ErrRP", "ErrYaw"]
RATE_COLUMNS = [
    "TimeUS",
    "RDes",
    "R",
    "ROut",
    "PDes",
    "P",
    "POut",
    "YDes",
    "Y",
    "YOut",
    "ADes",
    "A",
    "AOut",
]
PSC_COLUMNS = "TimeUS,TP{a},P{a},DV{a},TV{a},V{a},DA{a},TA{a},A{a}"
FORMATS = {
    "ATT": "QccccCCCC",
    "RATE": "Q" + "f" * 12,
    "PIDR": "Qffffff",
    "PIDP": "Qffffff",
    "PIDY": "Qffffff",
    "CTUN": "Qfffff",
    "PSCN": "Qffffffff",
    "PSCE": "Qffffffff",
    "PSCD": "Qffffffff",
    "XKF1": "QBccCfffffffccce",
    "MSG": "QZ",
}


def copter_flight(n=400, t0_us=30_000_000, rate=True):
    """A roll relay test at 400 Hz (ATT, RATE or PIDx), 10 Hz CTUN and position."""
    t = t0_us + np.arange(n, dtype=np.uint64) * 2500
    s = (t - t0_us) * 1e-6
    roll = 3.0 * np.sin(2 * np.pi * 3 * s)
    relay = np.where(np.sin(2 * np.pi * 3 * s - 0.4) > 0, 0.12, -0.08)
    zeros = np.zeros(n)
    att = dict.fromkeys(ATT_COLUMNS, zeros)
    att |= {"TimeUS": t, "Roll": roll, "DesRoll": zeros, "Pitch": -1.5 + zeros, "Yaw": 350 + s}
    messages = {"ATT": att}
    if rate:
        columns = dict.fromkeys(RATE_COLUMNS, zeros)
        columns |= {"TimeUS": t + 5, "ROut": relay, "POut": -relay / 2, "YOut": 0.01 + zeros}
        columns["AOut"] = 0.42 + 0.01 * np.sin(s)
        messages["RATE"] = columns
    else:
        for k, axis in enumerate("RPY"):
            messages[f"PID{axis}"] = {
                "TimeUS": t + 5 + k,
                "Des": zeros,
                "P": relay * (k + 1),
                "I": 0.003 + zeros,
                "D": -0.001 * np.cos(s),
                "FF": 0.0005 + zeros,
                "AFF": zeros,
            }
    m = n // 40
    slow = t[::40][:m] + 11
    messages["CTUN"] = {
        "TimeUS": slow,
        "ThI": np.zeros(m),
        "ThO": np.full(m, 0.4),
        "DAlt": np.full(m, 5.0),
        "Alt": 5.0 + 0.1 * np.arange(m),
        "CRt": np.zeros(m),
    }
    for axis, base in (("N", 1.0), ("E", -2.0), ("D", -5.0)):
        columns = {c: np.full(m, base) for c in PSC_COLUMNS.format(a=axis).split(",")}
        columns["TimeUS"] = slow + 3
        columns[f"P{axis}"] = base + 0.01 * np.arange(m)
        columns[f"TA{axis}"] = np.full(m, 0.25)
        messages[f"PSC{axis}"] = columns
    messages["MSG"] = {"TimeUS": np.array([t0_us + 1]), "Message": ["ArduCopter V4.5.0 (fixture)"]}
    return messages


def test_copter_round_trip_is_exact(tmp_path):
    messages = copter_flight()
    path = write_dataflash(tmp_path / "copter.bin", messages, FORMATS)
    assert detect_format(path) == "dataflash"
    data = read_log(str(path), ARDUPILOT)
    assert data.format == "dataflash"
    t0 = int(messages["ATT"]["TimeUS"][0])  # MSG at t0 + 1 comes later

    def seconds(t_us):
        return (np.asarray(t_us, dtype=np.int64) * 1000 - t0 * 1000).astype(float) * 1e-9

    att = messages["ATT"]
    for name, column, char in (("roll", "Roll", "c"), ("pitch", "Pitch", "c"), ("yaw", "Yaw", "C")):
        channel = data.channels[name]
        np.testing.assert_array_equal(channel.t, seconds(att["TimeUS"]))
        np.testing.assert_array_equal(channel.values, df_decoded(char, att[column]) * DEG)
        assert channel.rate_hz == pytest.approx(400)
    assert np.abs(data.channels["roll"].values).max() == pytest.approx(3.0 * DEG, abs=1e-4)
    rate = messages["RATE"]
    for name, column in (
        ("u_roll", "ROut"),
        ("u_pitch", "POut"),
        ("u_yaw", "YOut"),
        ("u_thrust", "AOut"),
    ):
        channel = data.channels[name]
        assert channel.source == f"RATE:{column}"
        np.testing.assert_array_equal(channel.values, df_decoded("f", rate[column]))
        np.testing.assert_array_equal(channel.t, seconds(rate["TimeUS"]))
    assert set(np.unique(data.channels["u_roll"].values)) == {np.float32(0.12), np.float32(-0.08)}
    for name, axis, sign in (("x", "N", 1), ("y", "E", 1), ("z", "D", -1)):
        channel = data.channels[name]
        assert channel.source == ("-" if sign < 0 else "") + f"PSC{axis}:P{axis}"
        np.testing.assert_array_equal(
            channel.values, sign * df_decoded("f", messages[f"PSC{axis}"][f"P{axis}"])
        )
        assert channel.rate_hz == pytest.approx(10)
    np.testing.assert_array_equal(data.channels["z_ref"].values, 5.0)
    # The trajectory's desired velocity and acceleration (DV*, DA*), down flipped up.
    for name, source, value in (("vx_ref", "PSCN:DVN", 1.0), ("vz_ref", "-PSCD:DVD", 5.0),
                                ("ay_ref", "PSCE:DAE", -2.0), ("az_ref", "-PSCD:DAD", 5.0)):  # fmt: skip
        assert data.channels[name].source == source
        np.testing.assert_array_equal(data.channels[name].values, value)
    np.testing.assert_array_equal(data.channels["a_x"].values, 0.25)
    np.testing.assert_array_equal(data.channels["a_y"].values, 0.25)
    assert data.missing == []
    last = max(int(np.max(m["TimeUS"])) for m in messages.values())
    assert data.duration_s == pytest.approx((last - t0) * 1e-6)


def test_pid_sums_are_the_commands_without_rate(tmp_path):
    messages = copter_flight(n=200, rate=False)
    path = write_dataflash(tmp_path / "norate.bin", messages, FORMATS)
    data = read_log(str(path), ARDUPILOT)
    for name, axis in (("u_roll", "R"), ("u_pitch", "P"), ("u_yaw", "Y")):
        pid = messages[f"PID{axis}"]
        expected = sum(df_decoded("f", pid[term]) for term in ("P", "I", "D", "FF"))
        channel = data.channels[name]
        assert channel.source == f"PID{axis}:Out"
        np.testing.assert_array_equal(channel.values, expected)
    assert data.channels["u_thrust"].source == "CTUN:ThO"
    np.testing.assert_array_equal(data.channels["u_thrust"].values, np.float32(0.4))
    with open_log(path) as reader:
        assert "Out" in reader.fields("PIDR")
        assert reader.has_field("PIDR", "Out")
        assert not reader.has_field("ATT", "Out")
        row = next(r for _, _, r in reader.messages({"PIDR"}))
        assert row["Out"] == row["P"] + row["I"] + row["D"] + row["FF"]


def test_streaming_matches_the_column_fast_path(tmp_path):
    messages = copter_flight(n=120)
    path = write_dataflash(tmp_path / "copter.bin", messages, FORMATS)
    with open_log(path) as reader:
        chosen, _ = _choose(
            ARDUPILOT.for_family("dataflash"), {t.name: t for t in reader.topics()}, "dataflash"
        )
        fast = reader.extract_sources(chosen)
        slow = _stream(reader, chosen)
    assert fast is not None
    assert set(fast) == set(slow)
    for name in fast:
        np.testing.assert_array_equal(fast[name][0], slow[name][0])
        np.testing.assert_array_equal(fast[name][1], slow[name][1])


def test_instances_topics_and_messages(tmp_path):
    n = 20
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 10_000
    cores = np.arange(n) % 2
    xkf1 = {
        c: np.zeros(n)
        for c in [
            "TimeUS",
            "C",
            "Roll",
            "Pitch",
            "Yaw",
            "VN",
            "VE",
            "VD",
            "dPD",
            "PN",
            "PE",
            "PD",
            "GX",
            "GY",
            "GZ",
            "OH",
        ]
    }
    xkf1 |= {"TimeUS": t, "C": cores, "PN": 10.0 + cores, "PE": -3.0 * cores, "PD": -2.0 - cores}
    messages = {"XKF1": xkf1, "MSG": {"TimeUS": t[:2], "Message": ["hello", "world"]}}
    path = write_dataflash(tmp_path / "ekf.bin", messages, FORMATS, instances={"XKF1": "C"})
    with DataflashReader(path) as reader:
        infos = {i.name: i for i in reader.topics()}
        assert set(infos) == {"XKF1", "XKF1[1]", "MSG"}
        assert infos["XKF1"].count == 10
        assert infos["XKF1"].type == FORMATS["XKF1"]
        assert infos["XKF1"].rate_hz == pytest.approx(50)
        rows = list(reader.messages())
        assert [r["Message"] for name, _, r in rows if name == "MSG"] == ["hello", "world"]
        assert {r["C"] for name, _, r in rows if name == "XKF1[1]"} == {1}
        offsets_order = [name for name, _, _ in rows]
        assert offsets_order[:3] == ["XKF1", "MSG", "XKF1[1]"]
        with pytest.raises(LogError, match="no message type 'ATT'"):
            reader.fields("ATT")
    data = read_log(str(path), ARDUPILOT)
    np.testing.assert_array_equal(data.channels["x"].values, 10.0)  # core 0
    np.testing.assert_array_equal(data.channels["z"].values, 2.0)
    assert data.channels["x"].source == "XKF1:PN"
    assert "roll" in data.missing


def test_old_time_ms_logs(tmp_path):
    n = 50
    t_ms = 2000 + np.arange(n, dtype=np.uint32) * 20
    att = {
        "TimeMS": t_ms,
        "Roll": np.linspace(-10, 10, n),
        "Pitch": np.zeros(n),
        "Yaw": np.zeros(n),
    }
    path = write_dataflash(tmp_path / "old.bin", {"ATT": att}, {"ATT": "Iccc"})
    data = read_log(str(path), ARDUPILOT)
    roll = data.channels["roll"]
    np.testing.assert_array_equal(
        roll.t, ((t_ms.astype(np.int64) - 2000) * 10**6).astype(float) * 1e-9
    )
    np.testing.assert_array_equal(roll.values, df_decoded("c", att["Roll"]) * DEG)


@pytest.mark.parametrize("cut", [1, 3, 7, 20])
def test_cut_tail_keeps_the_complete_records(tmp_path, cut):
    messages = copter_flight(n=80)
    whole = write_dataflash(tmp_path / "whole.bin", messages, FORMATS).read_bytes()
    last_att = whole.rindex(b"\xa3\x95\x81")  # ATT is type 129 here
    path = tmp_path / "cut.bin"
    path.write_bytes(whole[: last_att + cut])  # the last ATT record is incomplete
    data = read_log(str(path), ARDUPILOT)
    full = read_log(str(tmp_path / "whole.bin"), ARDUPILOT)
    assert data.channels["roll"].samples == full.channels["roll"].samples - 1
    np.testing.assert_array_equal(data.channels["roll"].values, full.channels["roll"].values[:-1])


@settings(max_examples=25, deadline=None)
@given(
    values=st.lists(
        st.floats(allow_nan=False, allow_infinity=False, width=32), min_size=1, max_size=40
    ),
    steps=st.lists(st.integers(1, 10**6), min_size=40, max_size=40),
    start=st.integers(0, 2**50),
    tail=st.binary(max_size=30),
)
def test_property_series_round_trip(tmp_path_factory, values, steps, start, tail):
    n = len(values)
    t = start + np.cumsum([0, *steps[: n - 1]]).astype(np.uint64)
    columns = dict.fromkeys(RATE_COLUMNS, np.zeros(n)) | {"TimeUS": t, "ROut": np.asarray(values)}
    path = tmp_path_factory.mktemp("df") / "p.bin"
    write_dataflash(path, {"RATE": columns}, FORMATS, tail=tail)
    data = read_log(str(path), ARDUPILOT)
    channel = data.channels["u_roll"]
    np.testing.assert_array_equal(
        channel.values, np.asarray(values, dtype=np.float32).astype(float)
    )
    expected_t = ((t.astype(np.int64) - int(t[0])) * 1000).astype(float) * 1e-9
    np.testing.assert_array_equal(channel.t, expected_t)


def assert_one_line(err: pytest.ExceptionInfo[LogError]) -> None:
    text = str(err.value)
    assert text
    assert "\n" not in text


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(b"", id="empty"),
        pytest.param(DATAFLASH_MAGIC, id="magic-only"),
        pytest.param(
            DATAFLASH_MAGIC + np.random.default_rng(5).bytes(5000), id="garbage-after-magic"
        ),
        pytest.param(np.random.default_rng(6).bytes(3000), id="garbage"),
        pytest.param(DATAFLASH_MAGIC + b"\xa3\x95" * 300, id="headers-only"),
    ],
)
def test_garbage_is_a_one_line_error(tmp_path, capfd, content):
    path = tmp_path / "bad.bin"
    path.write_bytes(content)
    with pytest.raises(LogError) as err, DataflashReader(path) as reader:
        reader.topics()
    assert_one_line(err)
    assert str(path) in str(err.value)
    if content.startswith(DATAFLASH_MAGIC):
        with pytest.raises(LogError) as err:
            read_log(str(path), ARDUPILOT)
        assert_one_line(err)
    out, errors = capfd.readouterr()
    assert out == ""
    assert errors == ""


def test_formats_only_is_an_error(tmp_path):
    messages = copter_flight(n=40)
    blob = write_dataflash(tmp_path / "x.bin", messages, FORMATS).read_bytes()
    first_data = 89 * (1 + len(messages))  # FMT of FMT, then one FMT (89 bytes) per type
    assert blob[first_data : first_data + 3] == b"\xa3\x95\x81"
    path = tmp_path / "formats.bin"
    path.write_bytes(blob[:first_data])
    with pytest.raises(LogError, match="no complete DataFlash data record") as err:
        read_log(str(path), ARDUPILOT)
    assert_one_line(err)


def test_real_excerpt_has_attitude_position_and_commands(capfd):
    real_bin = real_log("ardupilot_test.BIN")
    data = read_log(str(real_bin), ARDUPILOT)
    assert data.format == "dataflash"
    rates = {t.name: t.rate_hz for t in data.topics}
    for name in ("roll", "pitch", "yaw", "u_roll", "u_pitch", "u_yaw", "u_thrust"):
        assert name in data.channels, f"{name} missing; found {sorted(data.channels)}"
        assert np.all(np.isfinite(data.channels[name].values))
    assert {"x", "y", "z"} & set(data.channels)
    for name in ("roll", "pitch"):
        assert np.all(np.abs(data.channels[name].values) <= math.pi)
    assert np.all((data.channels["yaw"].values >= 0) & (data.channels["yaw"].values < 2 * math.pi))
    for name in ("roll", "pitch", "yaw"):
        assert data.channels[name].source == f"ATT:{name.title()} deg->rad"
        assert data.channels[name].rate_hz == pytest.approx(rates["ATT"], rel=1e-9)
        assert data.channels[name].rate_hz == pytest.approx(23.6, rel=0.05)
    # A plane on the ground (ArduPlane 3.8): PID sums as commands, AETR throttle.
    assert data.channels["u_roll"].source == "PIDR:Out"
    assert data.channels["u_thrust"].source == "AETR:Thr x0.01"
    assert data.channels["u_roll"].rate_hz == pytest.approx(rates["PIDR"], rel=1e-9)
    assert data.channels["x"].source == "NKF1:PN"
    assert np.abs(data.channels["z"].values).max() < 50
    assert 1.0 < data.duration_s < 1.1
    out, errors = capfd.readouterr()
    assert out == ""
    assert errors == ""


def test_real_excerpt_matches_pymavlink_record_by_record():
    from pymavlink import DFReader

    real_bin = real_log("ardupilot_test.BIN")
    reference = DFReader.DFReader_binary(str(real_bin))
    expected = []
    while (m := reference.recv_msg()) is not None:
        if m.get_type() not in {"FMT", "FMTU", "UNIT", "MULT"}:
            expected.append((m.get_type(), m.to_dict()))
    reference.close()
    with DataflashReader(real_bin) as reader:
        got = list(reader.messages())
        assert all(t == row["TimeUS"] * 1000 for _, t, row in got)
        chosen, _ = _choose(
            ARDUPILOT.for_family("dataflash"), {t.name: t for t in reader.topics()}, "dataflash"
        )
        # Streaming fails on a field the type lacks (CTUN DAlt in a plane log), where the
        # fast path reports the channel missing: compare the fields that are there.
        chosen = {k: s for k, s in chosen.items() if reader.has_field(s.topic, s.field)}
        fast = reader.extract_sources(chosen)
        slow = _stream(reader, chosen)
    assert len(got) == len(expected)
    for (name, _, row), (kind, record) in zip(got, expected, strict=True):
        assert name == kind
        record.pop("mavpackettype")
        row.pop("Out", None)
        assert row == record
    assert fast is not None
    for name in fast:
        np.testing.assert_array_equal(fast[name][0], slow[name][0])
        np.testing.assert_array_equal(fast[name][1], slow[name][1])


def test_real_excerpt_cut_further_still_reads(tmp_path):
    real_bin = real_log("ardupilot_test.BIN")
    path = tmp_path / "shorter.BIN"
    path.write_bytes(real_bin.read_bytes()[:40_001])
    data = read_log(str(path), ARDUPILOT)
    assert "roll" in data.channels
    assert 0 < data.channels["roll"].samples < 24


def test_a_format_of_length_zero_does_not_loop_the_indexer(tmp_path):
    """pymavlink's Python indexer steps by the FMT length: 0 looped it forever."""

    def fmt(type_id, name, length, chars, columns):
        return DATAFLASH_MAGIC + struct.pack("<BB4s16s64s", type_id, length, name, chars, columns)

    path = tmp_path / "zero.bin"
    path.write_bytes(
        fmt(0x80, b"FMT", 89, b"BBnNZ", b"Type,Length,Name,Format,Columns")
        + fmt(0x81, b"ATT", 0, b"Qc", b"TimeUS,Roll")
        + b"\xa3\x95\x81"
        + bytes(20)
    )
    with time_guard(20.0), pytest.raises(LogError, match="no complete DataFlash data record") as err:
        read_log(str(path), ARDUPILOT)
    assert "\n" not in str(err.value)
