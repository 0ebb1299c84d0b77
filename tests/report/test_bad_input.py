"""Bad input to ``dnnmrft report html|rrd``: one line, the documented exit code, nothing lost.

Both kinds check the workspace and the output before any work (before plotly or rerun
is needed), so these run without either.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"

KINDS = [("html", "r.html"), ("rrd", "f.rrd")]


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_an_empty_workspace_says_what_to_run_first(kind, name, tmp_path):
    result = run_in_process("report", kind, "-o", tmp_path / name, "--workspace", tmp_path)
    assert result.returncode == 4
    assert "dnnmrft identify" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / name).exists()


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_an_unwritable_output_is_refused_and_nothing_is_lost(kind, name, filled, tmp_path):
    result = run_in_process("report", kind, "-o", tmp_path / "no" / name, "--workspace", filled)
    assert result.returncode == 2
    assert len(result.stderr.strip().splitlines()) == 1
    existing = tmp_path / name
    existing.write_text("old")
    folder = run_in_process("report", kind, "-o", tmp_path, "--workspace", filled)
    assert folder.returncode == 2
    assert existing.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no staging left


# --------------------------------------------------------------------------- the output


def _one_error(result, code: int = 2, *words: str) -> str:
    """The one ``error:`` line of ``result`` (exit ``code``), holding each of ``words``."""
    lines = result.stderr.strip().splitlines()
    assert result.returncode == code, result.stderr
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize(("kind", "name"), KINDS)
def test_a_named_pipe_as_output_is_refused_and_stays_a_pipe(kind, name, filled, tmp_path):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    result = run_in_process("report", kind, "-o", fifo, "--workspace", filled)
    _one_error(result, 2, "named pipe", str(fifo))
    assert stat.S_ISFIFO(fifo.lstat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no staging left


@pytest.mark.parametrize("kind", ["html", "rrd"])
def test_a_device_as_output_is_refused_and_stays_a_device(kind, filled):
    before = Path("/dev/null").stat()
    result = run_in_process("report", kind, "-o", "/dev/null", "--workspace", filled)
    _one_error(result, 2, "a device", "/dev/null")
    after = Path("/dev/null").stat()
    assert stat.S_ISCHR(after.st_mode)
    assert (after.st_ino, after.st_rdev) == (before.st_ino, before.st_rdev)


@pytest.mark.parametrize("command", [("simulate", "--format", "csv"), ("report", "html")])
def test_simulate_and_the_reports_refuse_a_pipe_in_the_same_words(command, tmp_path):
    """One check for both (``staging.not_replaceable``): the same words, before any work."""
    fifo = tmp_path / "out"
    os.mkfifo(fifo)
    extra = ("--force",) if command[0] == "simulate" else ("--workspace", tmp_path / "ws")
    line = _one_error(run_in_process(*command, "-o", fifo, *extra), 2)
    assert "is a named pipe" in line
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


LONG = "a" * 300


@pytest.mark.parametrize(("kind", "name"), KINDS)
@pytest.mark.parametrize("where", ["output", "workspace", "workspace folder inside"])
def test_a_name_over_255_bytes_is_refused_in_one_line(kind, name, where, filled, tmp_path):
    out, space = tmp_path / name, filled
    if where == "output":
        out = tmp_path / LONG
    elif where == "workspace":
        space = tmp_path / LONG
    else:
        space = tmp_path / LONG / "ws"
    line = _one_error(run_in_process("report", kind, "-o", out, "--workspace", space), 2)
    assert "300 bytes long" in line
    assert "at most 255" in line
    assert sorted(tmp_path.iterdir()) == []


@pytest.mark.parametrize(("kind", "name"), KINDS)
@pytest.mark.parametrize("nested", [False, True])
def test_a_file_as_workspace_is_bad_input_as_for_identify(kind, name, nested, tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    space = afile / "sub" if nested else afile
    result = run_in_process("report", kind, "-o", tmp_path / name, "--workspace", space)
    _one_error(result, 2, "is not a folder", f"{afile} is a regular file")
    assert afile.read_text() == "not a folder"
    assert not (tmp_path / name).exists()


def test_identify_refuses_a_file_as_workspace_in_the_same_words(tmp_path):
    afile = tmp_path / "afile"
    afile.write_text("")
    result = run_in_process("identify", SAMPLES / "qdrone_mrft.bag", "--workspace", afile)
    _one_error(result, 2, "is not a folder", f"{afile} is a regular file")


def _full_disk(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _full_disk_in_rerun(*_args, **_kwargs):
    msg = "Failed to write to file sink: No space left on device (os error 28)"
    raise RuntimeError(msg)


@pytest.mark.parametrize(
    ("kind", "name", "target", "attribute", "fail"),
    [
        ("html", "r.html", "dnnmrft_cli.report.html", "write_text_atomic", _full_disk),
        # each about 2.5 s on 2 cores: one of rerun's two writes in the default run
        pytest.param(
            "rrd", "f.rrd", "dnnmrft_cli.report.rrd", "apply_umask", _full_disk,
            marks=pytest.mark.slow,
        ),
        ("rrd", "f.rrd", "rerun.RecordingStream", "save", _full_disk_in_rerun),
        pytest.param(
            "rrd", "f.rrd", "rerun.RecordingStream", "flush", _full_disk_in_rerun,
            marks=pytest.mark.slow,
        ),
    ],
    ids=["html-write", "rrd-staged", "rrd-save", "rrd-flush"],
)
def test_a_full_disk_is_one_line_and_the_old_output_is_kept(
    kind, name, target, attribute, fail, filled, tmp_path, monkeypatch
):
    if target.startswith("rerun"):
        rerun = pytest.importorskip("rerun")
        monkeypatch.setattr(rerun.RecordingStream, attribute, fail)
    else:
        monkeypatch.setattr(f"{target}.{attribute}", fail)
    out = tmp_path / name
    out.write_text("old")
    result = run_in_process("report", kind, "-o", out, "--workspace", filled)
    _one_error(result, 2, "No space left on device", str(out))
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no staging left


def test_a_rerun_error_that_is_no_io_error_stays_a_bug(filled, tmp_path, monkeypatch):
    rerun = pytest.importorskip("rerun")

    def broken(*_args, **_kwargs):
        msg = "something inside rerun went wrong"
        raise RuntimeError(msg)

    monkeypatch.setattr(rerun.RecordingStream, "save", broken)
    result = run_in_process("report", "rrd", "-o", tmp_path / "f.rrd", "--workspace", filled)
    assert result.returncode == 1
    assert "Traceback" in result.stderr
    assert sorted(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- workspace files


def _at(data: dict, where: str) -> tuple[dict, str]:
    """The object holding the dotted field ``where`` (``"series.t"``), and its key."""
    *path, key = where.split(".")
    for part in path:
        data = data[part]
    return data, key


def _drop(where: str):
    def change(data):
        holder, key = _at(data, where)
        del holder[key]

    return change


def _set(where: str, value):
    def change(data):
        holder, key = _at(data, where)
        holder[key] = value

    return change


def _shorten(where: str):
    def change(data):
        holder, key = _at(data, where)
        holder[key] = holder[key][:-1]

    return change


def _hand_entered(value):
    """An identification entered by hand (loop and process only), K = ``value``."""

    def change(data):
        process = dict(data["process"])
        if value is _MISSING:
            del process["K"]
        else:
            process["K"] = value
        data.clear()
        data.update({"schema": "dnnmrft.identification/2", "loop": "roll", "process": process})

    return change


_MISSING = object()
ROLL_ID = "identification/roll.json"
ROLL_TUNING = "tuning/roll.json"
#: (file, change, words the error line holds): each wrong beyond its schema.
MALFORMED = {
    "replay without log": ("replay.json", _drop("log"), ["replay.json", "log", "missing"]),
    "replay series not numbers": ("replay.json", _set("series.t", ["a", "b"]),
                                  ["replay.json", "series.t[0]", "number"]),
    "replay series unequal": ("replay.json", _shorten("series.measured"),
                              ["replay.json", "series", "measured"]),
    "replay series flat": ("replay.json", _set("series.reference", [1.0, 2.0]),
                           ["replay.json", "series", "reference"]),
    "replay plane axes 5 7": ("replay.json", _set("plane_axes", [5, 7]),
                              ["replay.json", "plane_axes"]),
    "replay plane axes equal": ("replay.json", _set("plane_axes", [1, 1]),
                                ["replay.json", "plane_axes"]),
    "what_ifs not a list": ("replay.json", _set("what_ifs", {"label": "x"}),
                            ["replay.json", "what_ifs", "list"]),
    "tuning without gains": (ROLL_TUNING, _drop("gains"), ["roll.json", "gains", "missing"]),
    "alternatives a string": (ROLL_ID, _set("alternatives", "abc"),
                              ["roll.json", "alternatives"]),
    "identified K true": (ROLL_ID, _set("process.K", value=True), ["roll.json", "process", "K"]),
    "identified K NaN": (ROLL_ID, _set("process.K", None), ["roll.json", "process", "K"]),
    "identified K negative": (ROLL_ID, _set("process.K", -1.0), ["roll.json", "process", "K"]),
    "identified K missing": (ROLL_ID, _drop("process.K"), ["roll.json", "process", "K"]),
    "identified K a list": (ROLL_ID, _set("process.K", [68.0, 70.0]),
                            ["roll.json", "process"]),
    "tuning K a list": (ROLL_TUNING, _set("process.K", [68.0, 70.0]),
                        ["roll.json", "process"]),
    "hand-entered K true": (ROLL_ID, _hand_entered(value=True), ["roll.json", "process", "K"]),
    "hand-entered K NaN": (ROLL_ID, _hand_entered(None), ["roll.json", "process", "K"]),
    "hand-entered K negative": (ROLL_ID, _hand_entered(-1.0), ["roll.json", "process", "K"]),
    "hand-entered K missing": (ROLL_ID, _hand_entered(_MISSING), ["roll.json", "process", "K"]),
    "tuning K true": (ROLL_TUNING, _set("process.K", value=True), ["roll.json", "process", "K"]),
    "tuning K negative": (ROLL_TUNING, _set("process.K", -1.0), ["roll.json", "process", "K"]),
}  # fmt: skip


@pytest.fixture(scope="module")
def malformed_spaces(filled, tmp_path_factory) -> dict[str, Path]:
    """One copy of the filled workspace per case of :data:`MALFORMED`, its file changed."""
    spaces = {}
    for case, (name, change, _) in MALFORMED.items():
        space = tmp_path_factory.mktemp("bad") / "ws"
        shutil.copytree(filled, space)
        path = space / name
        data = json.loads(path.read_text())
        change(data)
        path.write_text(json.dumps(data))
        spaces[case] = space
    return spaces


@pytest.mark.parametrize(("kind", "name"), KINDS)
@pytest.mark.parametrize("case", list(MALFORMED))
def test_a_workspace_file_wrong_beyond_its_schema_is_one_line(
    case, kind, name, malformed_spaces, tmp_path
):
    words = MALFORMED[case][2]
    result = run_in_process(
        "report", kind, "-o", tmp_path / name, "--workspace", malformed_spaces[case]
    )
    _one_error(result, 2, *words)
    assert not (tmp_path / name).exists()


# --------------------------------------------------------------------------- log text

#: Characters that act instead of showing: escape, bell, right-to-left override.
ACTING = {"\x1b": "\\x1b", "\x07": "\\x07", "\u202e": "\\u202e"}


@pytest.fixture(scope="module")
def acting_space(tmp_path_factory) -> tuple[Path, Path]:
    """A replay of a log whose file name and a column hold ESC, BEL and U+202E."""
    folder = tmp_path_factory.mktemp("acting")
    log = folder / "fl\x1b[31might\u202elvc.csv"
    rows = ["t,x,y,z,x_ref,y_ref,z_ref,be\x07ll\x1b[0m\u202e"]
    rows += [f"{0.01 * i:.2f},{0.001 * i:.4f},0,1,{0.001 * i:.4f},0,1,0" for i in range(400)]
    log.write_text("\n".join(rows) + "\n", encoding="utf-8")
    space = folder / "ws"
    result = run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", space)
    assert result.returncode == 0, result.stderr
    replay = space / "replay.json"
    data = json.loads(replay.read_text())
    data["notes"] = [*data["notes"], "a note with a bell\x07 and an override\u202e"]
    replay.write_text(json.dumps(data))
    return space, log


def test_control_characters_are_shown_escaped_on_the_page(acting_space, tmp_path):
    space, _ = acting_space
    out = tmp_path / "r.html"
    result = run_in_process("report", "html", "-o", out, "--workspace", space)
    assert result.returncode == 0, result.stderr
    page = out.read_text(encoding="utf-8")
    body = page[page.index("</head>") :]  # plotly.js itself holds such characters
    for raw, shown in ACTING.items():
        assert raw not in body
        assert shown in body
    assert "fl\\x1b[31might\\u202elvc.csv" in body
    assert "a note with a bell\\x07 and an override\\u202e" in body


def test_control_characters_are_shown_escaped_in_the_recording(acting_space, tmp_path):
    rr = pytest.importorskip("rerun")
    space, _ = acting_space
    out = tmp_path / "f.rrd"
    result = run_in_process("report", "rrd", "-o", out, "--workspace", space, "--json")
    assert result.returncode == 0, result.stderr
    entities = json.loads(result.stdout)["entities"]
    root = "/" + rr.escape_entity_path_part("fl\\x1b[31might\\u202elvc.csv")
    assert f"{root}/world/replay" in entities
    for entity in entities:
        assert not any(raw in entity for raw in ACTING), entity
    assert not any(raw in text for text in _recorded_texts(out) for raw in ACTING)


def _recorded_texts(path: Path) -> list[str]:
    """Every string in the recording's chunks (names, text entries), from rerun's reader."""
    rr = pytest.importorskip("rerun")

    def strings(value) -> list[str]:
        if isinstance(value, str):
            return [value]
        if isinstance(value, list):
            return [s for v in value for s in strings(v)]
        return []

    texts = []
    for chunk in rr.chunk.RrdReader(path).stream():
        for column in chunk.to_record_batch().columns:
            if "string" in str(column.type):
                texts += strings(column.to_pylist())
    assert texts
    return texts


def _acting_view():
    """A report view whose log, channel, topic, segment and note names act."""
    import numpy as np

    from dnnmrft_cli.report.view import ChannelView, LogView, ReportView, SegmentView, TopicView

    t = np.linspace(0.0, 2.0, 201)
    name = "ro\x1bll\x07\u202e"
    log = LogView(
        path="/logs/fl\x1bight\u202e.csv", format="csv", duration_s=2.0, profile="p\x07",
        topics=(TopicView(f"/{name}", "t\x1b", 201, 100.0),),
        channels=(ChannelView(name, f"col {name}", t, np.sin(t), 100.0),),
        segments=(SegmentView(name, 0.5, 1.5, 0.1, -0.7, 0.2, 5, (0.0, 0.0)),),
    )  # fmt: skip
    return ReportView(
        root="ws\u202e", logs={log.path: log}, flight=log.path, notes=(f"note {name}",)
    )


def test_the_renderers_escape_every_name_they_are_given(tmp_path):
    from dnnmrft_cli.report.html import render_html

    page = tmp_path / "r.html"
    render_html(_acting_view(), page, "/* plotly */")
    text = page.read_text(encoding="utf-8")
    assert not any(raw in text for raw in ACTING)
    assert "ro\\x1bll\\x07\\u202e" in text
    rr = pytest.importorskip("rerun")
    from dnnmrft_cli.report.rrd import render_rrd

    out = tmp_path / "f.rrd"
    summary = render_rrd(_acting_view(), out, rr)
    assert not any(raw in e for e in summary.entities for raw in ACTING)
    texts = _recorded_texts(out)
    assert not any(raw in text for text in texts for raw in ACTING)
    assert any("ro\\x1bll\\x07\\u202e" in text for text in texts)


# --------------------------------------------------------------------------- Ctrl-C

_INTERRUPT_AS_THE_STREAM_IS_MADE = """
import os, signal, sys
import rerun.recording_stream as stream

made = stream.bindings.new_recording

def interrupted(*args, **kwargs):
    os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C just as the staging folder is there
    return made(*args, **kwargs)

stream.bindings.new_recording = interrupted
from dnnmrft_cli.cli.app import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow  # about 4 s on 2 cores
def test_ctrl_c_as_the_recording_starts_is_only_interrupted(filled, tmp_path):
    pytest.importorskip("rerun")
    out = tmp_path / "f.rrd"
    done = subprocess.run(
        [sys.executable, "-c", _INTERRUPT_AS_THE_STREAM_IS_MADE, "report", "rrd", "-q",
         "-o", str(out), "--workspace", str(filled)],
        capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip() == "interrupted"
    assert sorted(tmp_path.iterdir()) == []
