"""Progress: what the library reports (``steps``) and what the command line draws.

The library's calls report their stages to a ``steps`` callback; the command line draws
them as Rich bars on stderr only when stderr is a terminal and the command runs for over
a second, and ``--quiet`` drops them with the notes. The terminal is a real
pseudo-terminal here (``pty``), with the command in its own process.
"""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dnnmrft_cli.progress import counted, stage

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples" / "flights"


class Recorder:
    def __init__(self):
        self.calls: list[tuple[str, int, int | None]] = []

    def __call__(self, label, done, total):
        self.calls.append((label, done, total))

    def labels(self):
        return list(dict.fromkeys(label for label, _, _ in self.calls))

    def last(self, label):
        return [c for c in self.calls if c[0] == label][-1]


def test_counted_reports_each_item_and_the_end():
    rec = Recorder()
    assert list(counted(rec, "loops", ["a", "b", "c"])) == ["a", "b", "c"]
    assert rec.calls == [("loops", 0, 3), ("loops", 1, 3), ("loops", 2, 3), ("loops", 3, 3)]
    assert list(counted(None, "loops", iter("ab"))) == ["a", "b"]  # no callback: nothing
    stage(None, "x")


def test_inspect_reports_the_reading_and_each_loop_searched():
    from dnnmrft_cli.mrft.inspection import inspect_log

    rec = Recorder()
    found = inspect_log(SAMPLES / "qdrone_mrft.bag", steps=rec)
    assert rec.labels() == ["reading qdrone_mrft.bag", "finding MRFT segments"]
    assert rec.calls[0] == ("reading qdrone_mrft.bag", 0, None)  # size unknown
    _, done, total = rec.last("finding MRFT segments")
    assert done == total == len(found.loops_checked)


def test_a_replay_reports_the_seconds_flown():
    import dnnmrft_cli as d

    rec = Recorder()
    result = d.replay(SAMPLES / "qdrone_figure8.csv", vehicle="qdrone", seed=102, write=False,
                      wind_m_s=2.0, steps=rec)  # fmt: skip
    assert rec.labels()[0] == "reading qdrone_figure8.csv"
    for label in ("flying the replay", "flying the what-if"):
        flown = [done for lab, done, _ in rec.calls if lab == label]
        assert flown == sorted(flown)  # never backwards
        _, done, total = rec.last(label)
        span = result.window_s[1] - result.window_s[0]
        assert done == total >= span  # the whole flight, in seconds


def _in_a_terminal(*args: str, timeout: float = 120.0) -> tuple[int, str, str]:
    """Run ``dnnmrft ARGS`` with stderr on a pseudo-terminal: (code, stdout, terminal)."""
    leader, follower = pty.openpty()
    env = {**os.environ, "COLUMNS": "120", "TERM": "xterm-256color"}
    env.pop("NO_COLOR", None)
    proc = subprocess.Popen(
        [sys.executable, "-m", "dnnmrft_cli", *args],
        stdout=subprocess.PIPE, stderr=follower, stdin=subprocess.DEVNULL, env=env, cwd=ROOT,
    )  # fmt: skip
    os.close(follower)
    seen = bytearray()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([leader], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the follower side closed
                break
            if not chunk:
                break
            seen += chunk
        elif proc.poll() is not None:
            break
    out = proc.stdout.read().decode() if proc.stdout else ""
    code = proc.wait(timeout=10)
    os.close(leader)
    return code, out, seen.decode(errors="replace")


@pytest.mark.slow
def test_a_long_command_draws_bars_on_a_terminal_and_quiet_draws_none(tmp_path):
    args = ("simulate", "--scenario", "figure8", "--laps", "20", "--seed", "1")
    code, out, terminal = _in_a_terminal(*args, "-o", str(tmp_path / "a.csv"))
    assert code == 0, terminal
    assert "flying" in terminal  # the bar's label, drawn on stderr
    assert "RMSE" in out  # the result table still goes to stdout, whole
    code, out, terminal = _in_a_terminal(*args, "-o", str(tmp_path / "b.csv"), "--quiet")
    assert code == 0, terminal
    assert "flying" not in terminal
    assert "note:" not in terminal
    assert "RMSE" in out


def test_bars_are_not_drawn_into_a_pipe(tmp_path):
    from tests.cli.test_cli import run_in_process

    result = run_in_process(
        "replay", SAMPLES / "qdrone_figure8.csv", "--vehicle", "qdrone", "--workspace", tmp_path
    )
    assert result.returncode == 0, result.stderr
    assert "flying" not in result.stderr  # stderr is not a terminal here
    assert "reading" not in result.stderr


def test_quiet_drops_the_notes_and_keeps_the_result(tmp_path):
    import shutil

    from tests.cli.test_cli import run_in_process

    shutil.copytree(ROOT / "samples" / "qdrone", tmp_path, dirs_exist_ok=True)  # roll and y
    replay = ("replay", SAMPLES / "qdrone_figure8.bag", "--workspace", tmp_path, "--json")
    loud = run_in_process(*replay)
    quiet = run_in_process(*replay, "--quiet")
    assert loud.returncode == quiet.returncode == 0
    assert "note:" in loud.stderr  # the identified vehicle's notes
    assert "note:" not in quiet.stderr
    assert quiet.stdout.strip().startswith("{")


@pytest.mark.parametrize(
    "command",
    [("inspect",), ("identify",), ("tune",), ("margins",), ("plan",), ("simulate",),
     ("replay",), ("report", "html"), ("report", "rrd"), ("train",), ("evaluate",)],
)  # fmt: skip
def test_every_command_takes_quiet_and_json(command):
    from tests.cli.test_cli import run_in_process

    result = run_in_process(*command, "--help")
    assert result.returncode == 0
    assert "--quiet" in result.stdout
    assert "--json" in result.stdout


def test_train_without_json_prints_a_line_per_domain(capsys):
    from dnnmrft_cli.cli.train_command import print_training
    from dnnmrft_cli.training.train import QUICK
    from dnnmrft_cli.training.training_run import DomainReport, TrainingRun

    inner = DomainReport("inner", 5, 29, 58, 0, 0.672, 5.2)
    run = TrainingRun("/m", QUICK, 4.6, inner, None, 22.0)
    print_training(run)
    out = capsys.readouterr().out.splitlines()
    assert out == [
        "inner: 5 classes, 58 samples of 29 processes (0 lost), train accuracy 0.672, 5 s",
        "models written to /m in 22 s (class tables 5 s)",
    ]
