from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dnnmrft_cli.logs.base import Channel, LogError, Source
from dnnmrft_cli.logs.fields import get_field, loop_code, source_value
from dnnmrft_cli.logs.profiles import builtin_profiles, load_profile
from dnnmrft_cli.loops import MARKER_CODES


@settings(max_examples=60, deadline=None)
@given(
    roll=st.floats(-3.1, 3.1),
    pitch=st.floats(-1.5, 1.5),
    yaw=st.floats(-3.1, 3.1),
)
def test_quaternion_transforms_against_scipy(roll, pitch, yaw):
    x, y, z, w = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat()
    message = SimpleNamespace(pose=SimpleNamespace(orientation=SimpleNamespace(x=x, y=y, z=z, w=w)))
    got = [
        source_value(message, Source("/p", "pose.orientation", f"quaternion_{a}"))
        for a in ("roll", "pitch", "yaw")
    ]
    expected = Rotation.from_quat([x, y, z, w]).as_euler("ZYX")[::-1]
    np.testing.assert_allclose(got, expected, atol=1e-9)
    # The same quaternion as a w, x, y, z array (PX4's q) and as a dict (JSON).
    q = {"q": [w, x, y, z]}
    assert source_value(q, Source("t", "q", "quaternion_yaw", order="wxyz")) == pytest.approx(got[2], abs=1e-9)
    as_dict = {"o": {"x": x, "y": y, "z": z, "w": w}}
    assert source_value(as_dict, Source("t", "o", "quaternion_roll")) == pytest.approx(got[0], abs=1e-9)


def test_field_paths():
    message = {"a": {"b": [1.0, {"c": 2.5}]}, "control": [0.1, 0.2]}
    assert get_field(message, "a.b[0]") == 1.0
    assert get_field(message, "a.b[1].c") == 2.5
    assert get_field(SimpleNamespace(v=SimpleNamespace(x=3)), "v.x") == 3
    assert source_value(message, Source("t", "control[1]", scale=10.0, offset=1.0)) == pytest.approx(3.0)
    for bad in ("a.z", "a.b[5]", "a..b", "control[x]"):
        with pytest.raises(LogError):
            get_field(message, bad)


def test_loop_marker_codes():
    assert loop_code("roll") == MARKER_CODES["roll"]
    assert loop_code(" Z ") == MARKER_CODES["altitude"]
    assert loop_code(b"y") == MARKER_CODES["y"]
    assert loop_code("") == 0
    assert loop_code("wobble") == 0
    assert loop_code(float("nan")) == 0


def test_builtin_profiles_load():
    assert "dnnmrft" in builtin_profiles()
    for name in builtin_profiles():
        profile = load_profile(name)
        assert profile.channels


def test_user_profile_with_families_and_alternatives(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text(
        'name = "rig"\n'
        "[channels]\n"
        'roll = { topic = "/att", field = "r", scale = 0.0174533 }\n'
        "[ros.channels]\n"
        'u_roll = [{ topic = "/a", field = "x" }, { topic = "/b", field = "y" }]\n'
    )
    profile = load_profile(str(path))
    ros = profile.for_family("ros")
    assert [s.topic for s in ros["u_roll"]] == ["/a", "/b"]
    assert ros["roll"][0].scale == pytest.approx(math.radians(1), rel=1e-5)
    assert "u_roll" not in profile.for_family("csv")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = 'x'\n[channels]\nwobble = { field = 'a' }\n", "not a canonical channel"),
        ("[channels]\nroll = { topic = 'a' }\n", "'field' is required"),
        ("[channels]\nroll = { field = 'a', colour = 'red' }\n", "unknown key"),
        ("[channels]\nroll = { field = 'a', scale = 'big' }\n", "must be numbers"),
        ("[lidar.channels]\nroll = { field = 'a' }\n", "unknown table"),
        ("name = 'empty'\n", "maps no channel"),
        ("[channels\n", "not valid TOML"),
    ],
)
def test_bad_profiles(tmp_path, text, message):
    path = tmp_path / "p.toml"
    path.write_text(text)
    with pytest.raises(LogError, match=message) as info:
        load_profile(str(path))
    assert "\n" not in str(info.value)


def test_unknown_profile_lists_the_builtin_ones():
    with pytest.raises(LogError, match="dnnmrft"):
        load_profile("no-such-profile")


@pytest.mark.parametrize(
    ("source", "label"),
    [
        (Source("NKF1", "PD", scale=-1.0), "-NKF1:PD"),
        (Source("ATT", "Roll", scale=math.pi / 180), "ATT:Roll deg->rad"),
        (Source("ATT", "Yaw", scale=-math.pi / 180), "-ATT:Yaw deg->rad"),
        (Source("ATT", "Roll", scale=math.pi / 18000), "ATT:Roll cdeg->rad"),
        (Source("AETR", "Thr", scale=0.01), "AETR:Thr x0.01"),
        (Source("RCOU", "C3", scale=0.001, offset=-1.0), "RCOU:C3 x0.001 -1"),
        (Source("vehicle_attitude", "q", transform="quaternion_roll"), "vehicle_attitude:q quaternion_roll"),
        (Source("", "roll"), "roll"),
    ],
)
def test_source_label_shows_sign_and_conversion(source, label):
    assert source.label() == label
    assert source.path == (f"{source.topic}:{source.field}" if source.topic else source.field)


def test_every_builtin_channel_labels_its_conversion():
    for name in builtin_profiles():
        for family in load_profile(name).channels.values():
            for sources in family.values():
                for source in sources:
                    label = source.label()
                    assert label.startswith("-") == (source.scale < 0)
                    assert ("deg->rad" in label) == math.isclose(abs(source.scale), math.pi / 180)


def test_channel_rates_and_duration():
    t = np.concatenate([np.arange(10) * 0.01, 100 + np.arange(10) * 0.01])  # a long gap
    channel = Channel("roll", "ATT:Roll deg->rad", t, np.zeros(t.size))
    assert channel.samples == 20
    assert channel.duration_s == pytest.approx(100.09)
    assert channel.rate_hz == pytest.approx(19 / 100.09)
    assert channel.median_rate_hz == pytest.approx(100.0)
    single = Channel("z", "z", np.zeros(1), np.zeros(1))
    assert (single.duration_s, single.rate_hz, single.median_rate_hz) == (0.0, 0.0, 0.0)
