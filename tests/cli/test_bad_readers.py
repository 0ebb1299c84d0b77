"""Bad processes, logs and names, as a careless user gives them: one ``error:`` line each.

Every reproducer runs the command line in this process and checks its documented exit
code (docs/cli.md, "Exit codes"), that stderr is exactly one ``error:`` line naming the
file and the field or line (no traceback), and, for the terminal, that no control
character of a log reaches stdout or stderr unescaped.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import subprocess
from pathlib import Path

import pytest

from dnnmrft_cli.errors import EXIT_BAD_INPUT, EXIT_OK
from tests.conftest import QDRONE_Y, real_log

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "samples"
#: A flight of the sample vehicle with an MRFT test of every loop.
MRFT_CSV = SAMPLES / "flights" / "qdrone_mrft.csv"
FIGURE8_CSV = SAMPLES / "flights" / "qdrone_figure8.csv"

ROLL = {"kind": "soiptd", "K": 68.0, "T_prop": 0.064, "T1": 0.2494, "tau": 0.0009}
LATERAL = {"kind": "lateral", "K": 1.1516, "T2": 1.1629, "tau": 0.0005}
#: Every control character class the terminal must not receive raw.
CONTROLS = ("\x1b", "\x07", "\x08", "\r", "\x9b", "\u202e", "\u2066", "\u200f", "\u2028")


def run(*args: object) -> subprocess.CompletedProcess[str]:
    """The command line in this process: exit code, stdout, stderr."""
    from dnnmrft_cli.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return subprocess.CompletedProcess(list(args), code, out.getvalue(), err.getvalue())


def one_error(result: subprocess.CompletedProcess[str], code: int, *parts: str) -> str:
    """The one ``error:`` line of ``result`` (exit ``code``), holding each of ``parts``."""
    lines = result.stderr.splitlines()
    assert result.returncode == code, result.stderr
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    for part in parts:
        assert part in lines[0], (part, lines[0])
    return lines[0]


def workspace(tmp_path: Path, **records: dict[str, object]) -> Path:
    """A workspace whose identification/<loop>.json hold ``records`` (loop -> process)."""
    root = tmp_path / "ws"
    folder = root / "identification"
    folder.mkdir(parents=True)
    for loop, process in records.items():
        record = {"schema": "dnnmrft.identification/2", "loop": loop, "process": process}
        if loop in ("x", "y"):
            record["inner_loop"] = {"x": "pitch", "y": "roll"}[loop]
        (folder / f"{loop}.json").write_text(json.dumps(record))
    return root


# -- processes in workspace files ---------------------------------------------------------
#: A bad roll process -> the field the error names and a word of its reason.
BAD_ROLL = {
    "K true": ({**ROLL, "K": True}, "field process.K", "got true"),
    "K false": ({**ROLL, "K": False}, "field process.K", "got false"),
    "T1 true in a list": ({**ROLL, "T1": [True]}, "field process.T1[0]", "got true"),
    "K null": ({**ROLL, "K": None}, "field process.K", "finite"),
    "K NaN string": ({**ROLL, "K": "NaN"}, "field process.K", "finite"),
    "tau Infinity": ({**ROLL, "tau": "Infinity"}, "field process.tau", "finite"),
    "K negative": ({**ROLL, "K": -1}, "field process.K", "got -1"),
    "K zero": ({**ROLL, "K": 0}, "field process.K", "got 0"),
    "T_prop negative": ({**ROLL, "T_prop": -0.064}, "field process.T_prop", "got -0.064"),
    "K missing": ({k: v for k, v in ROLL.items() if k != "K"}, "field process", "K"),
    "K a string": ({**ROLL, "K": "68"}, "field process.K", "expected a number"),
    "K of 400 digits": ({**ROLL, "K": 10**400}, "field process.K", "expected a number"),
    "K a list": ({**ROLL, "K": [68.0, 70.0]}, "field process", "one process"),
    "K nested lists": ({**ROLL, "K": [[68.0]]}, "field process.K", "1-D"),
    "a lateral process": (LATERAL, "field process", "needs a soiptd process"),
    "kind unknown": ({**ROLL, "kind": "soiptd2"}, "field process", ""),
}


@pytest.mark.parametrize("case", list(BAD_ROLL))
@pytest.mark.parametrize("command", ["tune", "plan"])
def test_a_bad_inner_process_in_the_workspace_is_one_error(tmp_path, case, command):
    process, where, why = BAD_ROLL[case]
    ws = workspace(tmp_path, roll=process)
    args = ("tune", "--loop", "roll") if command == "tune" else ("plan", "--loop", "roll")
    line = one_error(run(*args, "--workspace", ws), EXIT_BAD_INPUT, where, why)
    assert str(ws / "identification" / "roll.json") in line


#: A bad y identification (its inner loop roll is fine) -> field and reason.
BAD_Y = {
    "an inner process": (ROLL, "field process", "needs a lateral process"),
    "K true": ({**LATERAL, "K": True}, "field process.K", "got true"),
    "T2 NaN": ({**LATERAL, "T2": None}, "field process.T2", "finite"),
    "K negative": ({**LATERAL, "K": -1.0}, "field process.K", "got -1"),
    "tau missing": ({k: v for k, v in LATERAL.items() if k != "tau"}, "field process", "tau"),
}


@pytest.mark.parametrize("case", list(BAD_Y))
@pytest.mark.parametrize("command", ["tune", "plan", "replay"])
def test_a_bad_lateral_process_in_the_workspace_is_one_error(tmp_path, case, command):
    process, where, why = BAD_Y[case]
    ws = workspace(tmp_path, roll=ROLL, y=process)
    args = {
        "tune": ("tune", "--loop", "y"),
        "plan": ("plan", "--loop", "y"),
        "replay": ("replay", FIGURE8_CSV),
    }[command]
    line = one_error(run(*args, "--workspace", ws), EXIT_BAD_INPUT, where, why)
    assert str(ws / "identification" / "y.json") in line


@pytest.mark.parametrize("command", ["tune", "plan", "identify"])
def test_a_lateral_process_for_an_inner_loop_is_refused_where_it_is_read(tmp_path, command):
    """identify reads roll.json as the inner loop of a y segment: it is refused there too."""
    ws = workspace(tmp_path, roll=LATERAL)
    args = {
        "tune": ("tune", "--loop", "y", "--process", QDRONE_Y),
        "plan": ("plan", "--loop", "y"),
        "identify": ("identify", MRFT_CSV, "--loop", "y"),
    }[command]
    one_error(run(*args, "--workspace", ws), EXIT_BAD_INPUT, "roll.json", "field process")


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("K=true,T_prop=0.064,T1=0.2494,tau=0.0009", "'K' is not a number"),
        ("K=-1,T_prop=0.064,T1=0.2494,tau=0.0009", "got -1"),
        ("K=0,T_prop=0.064,T1=0.2494,tau=0.0009", "got 0"),
        ("K=nan,T_prop=0.064,T1=0.2494,tau=0.0009", "not finite"),
        ("T_prop=0.064,T1=0.2494,tau=0.0009", "missing parameter(s) K"),
        (QDRONE_Y, "unknown parameter(s) T2"),
    ],
)
def test_a_bad_process_option_is_one_error(spec, why):
    one_error(run("tune", "--loop", "roll", "--process", spec, "--no-save"), EXIT_BAD_INPUT, why)


def _tuned_workspace(tmp_path: Path) -> Path:
    ws = workspace(tmp_path, roll=ROLL, y=LATERAL)
    assert run("tune", "--loop", "y", "--workspace", ws).returncode == EXIT_OK
    return ws


def test_a_tuning_file_of_the_wrong_process_kind_is_refused(tmp_path):
    """replay reads the gains of tuning/y.json: a y tuning of an inner process is refused."""
    ws = _tuned_workspace(tmp_path)
    path = ws / "tuning" / "y.json"
    tuning = json.loads(path.read_text())
    tuning["process"] = ROLL
    path.write_text(json.dumps(tuning))
    result = run("replay", FIGURE8_CSV, "--workspace", ws)
    one_error(result, EXIT_BAD_INPUT, str(path), "field process", "needs a lateral process")


@pytest.mark.parametrize(
    ("field", "value", "why"),
    [
        ("K", True, "got true"),
        ("K", -1.0, "got -1"),
        ("T2", None, "finite"),
    ],
)
def test_a_tuning_file_with_a_bad_process_value_is_refused(tmp_path, field, value, why):
    ws = _tuned_workspace(tmp_path)
    path = ws / "tuning" / "y.json"
    tuning = json.loads(path.read_text())
    tuning["process"][field] = value
    path.write_text(json.dumps(tuning))
    result = run("replay", FIGURE8_CSV, "--workspace", ws)
    one_error(result, EXIT_BAD_INPUT, str(path), f"field process.{field}", why)


# -- CSV line ends and headers --------------------------------------------------------------
def test_a_csv_with_only_carriage_returns_is_read_as_with_line_feeds(tmp_path):
    """Old Mac line ends: the same channels and the same values as the \\n file."""
    text = MRFT_CSV.read_text()
    lf, cr = tmp_path / "lf.csv", tmp_path / "cr.csv"
    lf.write_text(text)
    cr.write_bytes(text.replace("\n", "\r").encode())
    a, b = run("inspect", lf, "--json"), run("inspect", cr, "--json")
    assert a.returncode == b.returncode == EXIT_OK, b.stderr
    first, second = json.loads(a.stdout), json.loads(b.stdout)
    del first["path"], second["path"]
    assert first == second


@pytest.mark.parametrize(
    ("content", "parts"),
    [
        (b"t,,roll\n0,1,2\n1,2,3\n", ("line 1 (the header)", "column 2 of 3 has no name")),
        (b"\n\nt,roll,\n0,1,\n", ("line 3 (the header)", "column 3 of 3 has no name")),
        (b"\rt,roll,\r0,1,\r", ("line 2 (the header)", "column 3 of 3 has no name")),
        (b"\r\ntime s\r\n0\r\n", ("line 2 (the header)", "cannot find the delimiter")),
        (b"t,roll,t\n0,1,2\n", ("line 1 (the header)", "repeated column name 't'")),
        (b't,roll\n0,"' + b"9" * 200_000 + b'"\n', ("line 2:", "field larger than")),
        (b"t,roll\r\n0,1\r\n1,2,3\r\n", ("line 3 has 3 fields",)),
        (b"t,roll\r0,1\r1,2,3\r", ("line 3 has 3 fields",)),
    ],
    ids=[
        "empty name",
        "empty last name",
        "cr only",
        "no delimiter",
        "repeated",
        "huge field",
        "crlf",
        "cr",
    ],
)
def test_a_bad_csv_header_or_line_is_one_error_naming_the_line(tmp_path, content, parts):
    path = tmp_path / "bad.csv"
    path.write_bytes(content)
    one_error(run("inspect", path), EXIT_BAD_INPUT, *parts)


# -- files that are not the log their name says ---------------------------------------------
LFS_POINTER = (
    "version https://git-lfs.github.com/spec/v1\n"
    "oid sha256:4d7a214614ab2935c943f9e0ff69d22eadbb8f32b1258daaa5e2ca24d17e2393\n"
    "size 1234567\n"
)


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("flight.mcap", "no MCAP file"),
        ("flight.bag", "no ROS1 bag"),
        ("flight.ulg", "no PX4 ULog"),
        ("00000001.BIN", "no ArduPilot DataFlash log"),
        ("flight.db3", "no ROS2 sqlite3 database"),
    ],
)
def test_a_git_lfs_pointer_is_named_as_one(tmp_path, name, kind):
    path = tmp_path / name
    path.write_text(LFS_POINTER)
    for command in (("inspect", path), ("identify", path, "--workspace", tmp_path / "ws")):
        one_error(run(*command), EXIT_BAD_INPUT, kind, "Git LFS pointer", "1234567 bytes")


def test_a_git_lfs_pointer_of_any_name_and_in_a_ros2_bag_is_named_as_one(tmp_path):
    path = tmp_path / "flight.csv"
    path.write_text(LFS_POINTER)
    one_error(run("inspect", path), EXIT_BAD_INPUT, "flight.csv is a Git LFS pointer")
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag_0.mcap").write_text(LFS_POINTER)
    (bag / "metadata.yaml").write_text(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
        "  relative_file_paths: [bag_0.mcap]\n"
    )
    one_error(run("inspect", bag), EXIT_BAD_INPUT, "bag_0.mcap is a Git LFS pointer")


@pytest.mark.parametrize(
    ("name", "content", "parts"),
    [
        ("a.mcap", b"t,roll\n0,1\n", ("no MCAP file", r"magic \x89MCAP0\r\n", "name it .csv")),
        ("a.ulg", b"\x00\x01\x02garbage", ("no PX4 ULog", r"ULog\x01\x12\x35", r"\x00\x01")),
        ("a.bin", b"ULog", ("no ArduPilot DataFlash log", r"\xa3\x95\x80")),
    ],
)
def test_a_file_named_for_a_binary_format_without_its_magic(tmp_path, name, content, parts):
    path = tmp_path / name
    path.write_bytes(content)
    one_error(run("inspect", path), EXIT_BAD_INPUT, *parts)


@pytest.mark.parametrize(
    "name", ["px4_sample_log_small.ulg", "px4_events_v114.ulg", "ardupilot_test.BIN"]
)
def test_the_real_logs_are_read_whatever_their_suffix(name):
    path = real_log(name)
    result = run("inspect", path, "--json")
    assert result.returncode == EXIT_OK, result.stderr
    assert json.loads(result.stdout)["format"] in ("ulog", "dataflash")


# -- control characters of a log on the terminal ---------------------------------------------
def _shown(text: str) -> bool:
    """Whether ``text`` holds none of :data:`CONTROLS` (nor any other C0 but newline)."""
    return not any(c in text for c in CONTROLS) and not re.search(r"[\x00-\x09\x0b-\x1f\x7f]", text)


#: A column name with every control of :data:`CONTROLS` but CR (a line end in a CSV).
HOSTILE = "z\x1b[31mRED\x07" + "".join(c for c in CONTROLS if c != "\r") + "[bold]x[/bold]"


def _hostile_csv(tmp_path: Path) -> tuple[Path, Path]:
    """A CSV whose column :data:`HOSTILE` is the z channel, and the profile that says so."""
    path = tmp_path / "hostile.csv"
    rows = "".join(f"{k * 0.01:.2f},{k}\n" for k in range(50))
    path.write_text(f"t,{HOSTILE}\n{rows}", encoding="utf-8")
    profile = tmp_path / "hostile.toml"
    profile.write_text(
        f'name = "hostile"\n[csv.channels]\nz = {{ field = {json.dumps(HOSTILE)} }}\n'
    )
    return path, profile


def test_control_characters_in_column_names_are_shown_escaped(tmp_path):
    path, profile = _hostile_csv(tmp_path)
    result = run("inspect", path, "--profile", profile)
    assert result.returncode == EXIT_OK, result.stderr
    assert _shown(result.stdout), repr(result.stdout)
    assert _shown(result.stderr), repr(result.stderr)
    flat = result.stdout.replace("\n", "").replace("│", "").replace(" ", "")
    assert r"\x1b[31mRED\x07" in flat  # the source column names the column, escaped
    assert "[bold]x[/bold]" in flat  # Rich markup shown, not applied
    shown = run("inspect", path, "--profile", profile, "--json")
    assert json.loads(shown.stdout)["channels"][0]["source"] == HOSTILE  # JSON keeps it
    assert _shown(shown.stdout)


def test_control_characters_in_an_error_message_are_shown_escaped(tmp_path):
    path, _ = _hostile_csv(tmp_path)
    result = run("inspect", path, "--time-column", "clock\x1b]0;pwned\x07")
    line = one_error(result, EXIT_BAD_INPUT, "no column", r"clock\x1b]0;pwned\x07")
    assert _shown(line)
    assert r"\x1b[31mRED\x07" in line  # the columns it lists
    assert r"\u202e" in line


def test_control_characters_of_a_bag_topic_are_shown_escaped(tmp_path):
    """A ROS1 bag whose topic name holds ESC and U+202E, read with a profile that names it."""
    from tests.logs.rosfixtures import write_dnnmrft_bag

    t = [0.0, 0.01, 0.02]
    path = write_dnnmrft_bag(tmp_path / "q.bag", "rosbag1", t, {"z": [1.0, 2.0, 3.0]})
    hostile = "/u\x1b[J\u202ep"  # as long as /uav/pose in UTF-8: the bag stays well formed
    assert len(hostile.encode()) == len(b"/uav/pose")
    path.write_bytes(path.read_bytes().replace(b"/uav/pose", hostile.encode()))
    profile = tmp_path / "hostile.toml"
    topic = hostile.replace("\x1b", "\\u001b").replace("\u202e", "\\u202e")
    profile.write_text(
        f'name = "hostile"\n[ros.channels]\nz = {{ topic = "{topic}", field = "pose.position.z" }}\n'
    )
    result = run("inspect", path, "--profile", profile)
    assert result.returncode == EXIT_OK, result.stderr
    assert _shown(result.stdout), result.stdout
    assert _shown(result.stderr), result.stderr
    assert "\\x1b[J\\u202ep" in result.stdout.replace("\n", "")


def test_a_shell_user_can_see_the_escapes():
    """The escapes are one helper's (shared with the page): a round trip through Python."""
    from dnnmrft_cli.printable import printable

    text = "a\x1bb\u202ec\x07d\udcff"
    shown = printable(text)
    assert shown == "a\\x1bb\\u202ec\\x07d\\udcff"
    assert shown.encode("utf-8")  # printable even with a lone surrogate in it
