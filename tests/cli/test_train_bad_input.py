"""Bad input to ``train``, ``evaluate`` and the model files: one line, its exit code, nothing lost.

Each reproducer is what a careless user gives (no torch, an output that is a file, a
seed of -1, a run of hours, a model file that is a pipe, a manifest nested 100,000 deep)
and must give the documented exit code and one ``error:`` line, within 60 s, before any
work; the models already there stay byte-identical after any failed or interrupted
``train``. The shipped models are never written: every test works on a copy.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from dnnmrft_cli.identification.model_files import MANIFEST, Models, models_folder
from tests.cli.test_cli import run_in_process

ROOT = Path(__file__).resolve().parents[2]
MRFT_BAG = ROOT / "samples" / "flights" / "qdrone_mrft.bag"
#: Every reproducer must answer within this [s] (the issue's bound).
LIMIT_S = 60
#: Why a read-only folder test skips (CI runs it again as an unprivileged user).
ROOT_WRITES = "running as a user who can write anywhere (root)"


def snapshot(folder: Path) -> dict[str, str]:
    """Every entry below ``folder`` (hidden ones too) and the sha256 of each file's bytes."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        if p.is_file()
        else "folder"
        for p in sorted(folder.rglob("*"))
    }


@pytest.fixture
def installed(tmp_path) -> Path:
    """A copy of the shipped models (the folder a plain ``train`` writes to)."""
    copy = tmp_path / "installed"
    shutil.copytree(models_folder(), copy, ignore=shutil.ignore_patterns("__pycache__"))
    return copy


def one_error_line(result: subprocess.CompletedProcess[str], code: int) -> str:
    assert result.returncode == code, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: "), lines[0]
    assert "Traceback" not in result.stderr
    return lines[0]


# --- train without torch: refused before any work ---------------------------------------

_NO_TORCH = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    sys.modules["torch"] = None  # an install without the train extra: import torch fails
    import dnnmrft_cli.identification.model_files as model_files

    model_files.models_folder = lambda: Path(sys.argv[1])  # the copy stands for the install
    from dnnmrft_cli.cli.app import main

    sys.exit(main(sys.argv[2:]))
    """
)


@pytest.mark.parametrize(
    "output",
    [None, "installed", "new/models"],
    ids=["installed models", "--output onto models", "--output a new folder"],
)
def test_train_without_torch_writes_nothing(installed, tmp_path, output):
    before = snapshot(installed)
    args = ["train", "--quick"]
    if output == "installed":
        args += ["--output", str(installed)]
    elif output is not None:
        args += ["--output", str(tmp_path / output)]
    result = subprocess.run(
        [sys.executable, "-c", _NO_TORCH, str(installed), *args],
        capture_output=True, text=True, timeout=LIMIT_S, check=False,
    )  # fmt: skip
    line = one_error_line(result, 2)
    assert "needs torch" in line
    assert "pip install 'dnnmrft[train]'" in line
    assert snapshot(installed) == before
    assert not (tmp_path / "new").exists()


# --- train onto an output that cannot take the models: exit 2 before any work -----------


def _no_work(*_args, **_kwargs):
    msg = "the work started before the input was checked"
    raise AssertionError(msg)


def _pipe(path: Path) -> Path:
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda t: (t / "f").write_text("mine") and t / "f", "is a regular file, not a folder"),
        (lambda _t: Path("/dev/null"), "is a device, not a folder"),
        (lambda t: _pipe(t / "p"), "is a named pipe, not a folder"),
        (
            lambda t: (t / "f").write_text("mine") and t / "f" / "models",
            "cannot be made: ",
        ),  # a file in place of a folder above it: refused as root too
        (lambda t: t / ("m" * 300), "bytes long; a file name has at most 255"),
        (
            lambda t: (t / "m").mkdir() or _pipe(t / "m" / "card.md").parent,
            "holds a named pipe as card.md, which is never replaced",
        ),
    ],
    ids=["a file", "/dev/null", "a pipe", "a file above", "a long name", "a pipe inside"],
)
def test_train_refuses_an_output_that_cannot_take_the_models(tmp_path, monkeypatch, make, message):
    from dnnmrft_cli.training import train, training

    monkeypatch.setattr(training, "require_torch", _no_work)
    monkeypatch.setattr(train, "_train_into", _no_work)
    target = make(tmp_path)
    before = snapshot(tmp_path)
    line = one_error_line(run_in_process("train", "--quick", "--output", target), 2)
    assert "cannot write the models folder" in line
    assert message in line
    assert snapshot(tmp_path) == before


def test_train_refuses_a_read_only_folder(installed, monkeypatch):
    from dnnmrft_cli.training import train, training

    monkeypatch.setattr(training, "require_torch", _no_work)
    monkeypatch.setattr(train, "_train_into", _no_work)
    before = snapshot(installed)
    installed.chmod(0o555)
    try:
        if os.access(installed, os.W_OK):
            pytest.skip(ROOT_WRITES)
        line = one_error_line(run_in_process("train", "--quick", "--output", installed), 2)
    finally:
        installed.chmod(0o755)
    assert line.endswith("is not writable")
    assert snapshot(installed) == before


# --- train that fails or is interrupted: the models as they were --------------------------


def _fake_run(new: dict[str, bytes]):
    """A training run that writes ``new`` into its staging folder at once."""
    from dnnmrft_cli.training.train import QUICK
    from dnnmrft_cli.training.training_run import TrainingRun

    def run(folder, staging, *_args):
        for name, data in new.items():
            (staging / name).write_bytes(data)
        return TrainingRun(str(folder), QUICK, 0.0, None, None, 0.0)

    return run


def _new_models(folder: Path) -> dict[str, bytes]:
    """Other bytes for every model file of ``folder`` (a different, complete model set)."""
    names = list(json.loads((folder / MANIFEST).read_text())["files"])
    return {name: (folder / name).read_bytes() + b"\n" for name in sorted(names)}


def _renames_then(monkeypatch, count: int, action) -> list[str]:
    """Let ``count`` renames into the models folder through, then call ``action``."""
    from dnnmrft_cli.training import model_output

    real = model_output.replace_onto
    done: list[str] = []

    def rename(staged: Path, target: Path) -> None:
        if len(done) == count:
            action()
        real(staged, target)
        done.append(target.name)

    monkeypatch.setattr(model_output, "replace_onto", rename)
    return done


def _interrupt() -> None:
    raise KeyboardInterrupt


@pytest.mark.parametrize("renamed", [0, 1, 3, 5], ids=lambda n: f"after {n} renames")
def test_an_interrupted_train_leaves_the_models_byte_identical(installed, monkeypatch, renamed):
    """Ctrl-C at any rename of the swap: every file already renamed is put back."""
    from dnnmrft_cli.training import train, training

    new = _new_models(installed)
    assert renamed < len(new) + 1  # the manifest is the last of len(new) + 1 renames
    before = snapshot(installed)
    monkeypatch.setattr(training, "require_torch", lambda: None)
    monkeypatch.setattr(train, "_train_into", _fake_run(new))
    done = _renames_then(monkeypatch, renamed, _interrupt)
    result = run_in_process("train", "--quick", "--output", installed)
    assert result.returncode == 130
    assert result.stderr.strip() == "interrupted"
    assert len(done) == renamed
    assert snapshot(installed) == before  # no staging entry left either
    Models.load(installed)


def test_a_failed_train_leaves_the_models_byte_identical(installed, monkeypatch):
    from dnnmrft_cli.training import train, training

    def full_disk(folder, staging, *_args):
        (staging / "inner.safetensors").write_bytes(b"half")
        raise OSError(28, "No space left on device")

    before = snapshot(installed)
    monkeypatch.setattr(training, "require_torch", lambda: None)
    monkeypatch.setattr(train, "_train_into", full_disk)
    line = one_error_line(run_in_process("train", "--quick", "--output", installed), 2)
    assert line == f"error: cannot write the models in {installed}: No space left on device"
    assert snapshot(installed) == before


def test_a_finished_train_swaps_every_file_and_the_manifest(installed, monkeypatch):
    from dnnmrft_cli.training import train, training

    new = _new_models(installed)
    monkeypatch.setattr(training, "require_torch", lambda: None)
    monkeypatch.setattr(train, "_train_into", _fake_run(new))
    done = _renames_then(monkeypatch, -1, _interrupt)  # never interrupts
    result = run_in_process("train", "--quick", "--output", installed, "--json")
    assert result.returncode == 0, result.stderr
    assert done == [*sorted(new), MANIFEST]  # the manifest last
    models = Models.load(installed)
    assert {name: models.read_bytes(name) for name in new} == new
    assert sorted(p.name for p in installed.iterdir() if p.name.startswith(".")) == []


_KILLED = textwrap.dedent(
    """
    import os, sys
    from pathlib import Path

    from dnnmrft_cli.training import model_output, train, training
    from dnnmrft_cli.training.train import QUICK
    from dnnmrft_cli.training.training_run import TrainingRun

    folder = Path(sys.argv[1])
    training.require_torch = lambda: None

    def run(folder, staging, *args):
        for name in ("card.md", "inner.safetensors"):
            (staging / name).write_bytes((folder / name).read_bytes() + b"\\n")
        return TrainingRun(str(folder), QUICK, 0.0, None, None, 0.0)

    real, done = model_output.replace_onto, []

    def rename(staged, target):
        if done:
            os._exit(9)  # killed in the middle of the swap: nothing is put back
        real(staged, target)
        done.append(target)

    train._train_into, model_output.replace_onto = run, rename
    from dnnmrft_cli.cli.app import main

    main(["train", "--quick", "--output", str(folder)])
    """
)


def test_a_train_killed_during_the_swap_fails_the_checksum(installed, tmp_path):
    """SIGKILL between two renames: the old manifest refuses the new file (exit 5), no mix."""
    killed = subprocess.run(
        [sys.executable, "-c", _KILLED, str(installed)],
        capture_output=True, text=True, timeout=LIMIT_S, check=False,
    )  # fmt: skip
    assert killed.returncode == 9, killed.stderr
    result = run_in_process(
        "identify", MRFT_BAG, "--models", installed, "--workspace", tmp_path / "ws"
    )
    line = one_error_line(result, 5)
    assert "card.md: its sha256" in line
    assert not (tmp_path / "ws").exists()


# --- evaluate: bad options and a card that cannot be written, before any work ------------


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--seed", "-1"], "--seed takes 0 to 4294967295 (2^32 - 1), got -1"),
        (["--seed", str(2**32)], "--seed takes 0 to 4294967295 (2^32 - 1), got 4294967296"),
        (
            ["--loop", "lateral", "--processes", "5000"],
            " h here (5000 lateral processes at ",  # the documented maximum: hours
        ),
        (["--processes", "5000", "--time-budget", "10"], "more than --time-budget 10 min"),
        (["--time-budget", "0"], "--time-budget takes minutes in (0, 10080], got 0"),
        (["--time-budget", "nan"], "--time-budget takes minutes in (0, 10080], got nan"),
        (["--time-budget", "1e9"], "--time-budget takes minutes in (0, 10080]"),
        (["--workers", "0"], "an evaluation runs on 1 to"),
    ],
)
def test_evaluate_refuses_bad_options_before_any_work(monkeypatch, args, message):
    from dnnmrft_cli.training import evaluation_run as evaluation

    monkeypatch.setattr(evaluation, "evaluate", _no_work)
    line = one_error_line(run_in_process("evaluate", *args), 2)
    assert message in line
    if "would take" in line:
        assert line.endswith(
            "measured), more than --time-budget"
            f" {10 if '10' in args else 60} min: give fewer --processes, more --workers or a"
            " larger --time-budget"
        )


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda t: (t / "f").write_text("mine") and t / "f", "is a regular file, not a folder"),
        (lambda t: t / "none", "does not exist"),
        (
            lambda t: (t / "installed" / "card.md").unlink()
            or _pipe(t / "installed" / "card.md").parent,
            "holds a named pipe as card.md, which is never replaced",
        ),
        (
            lambda t: (t / "installed" / MANIFEST).unlink()
            or (t / "installed" / MANIFEST).mkdir()
            or t / "installed",
            "holds a folder as manifest.json, which is never replaced",
        ),
    ],
    ids=["a file", "nothing", "a pipe as the card", "a folder as the manifest"],
)
def test_evaluate_write_card_refuses_a_folder_it_cannot_write(
    installed, tmp_path, monkeypatch, make, message
):
    from dnnmrft_cli.training import evaluation_run as evaluation

    monkeypatch.setattr(evaluation, "evaluate", _no_work)
    target = make(tmp_path)
    before = snapshot(tmp_path)
    line = one_error_line(
        run_in_process("evaluate", "--processes", "2", "--models", target, "--write-card"), 2
    )
    assert line.startswith(f"error: cannot write the models folder {target}: it ")
    assert message in line
    assert snapshot(tmp_path) == before


def test_evaluate_write_card_refuses_a_read_only_models_folder(installed, monkeypatch):
    from dnnmrft_cli.training import evaluation_run as evaluation

    monkeypatch.setattr(evaluation, "evaluate", _no_work)
    installed.chmod(0o555)
    try:
        if os.access(installed, os.W_OK):
            pytest.skip(ROOT_WRITES)
        result = run_in_process("evaluate", "--models", installed, "--write-card")
    finally:
        installed.chmod(0o755)
    assert one_error_line(result, 2).endswith("is not writable")


# --- model files that are no model files: exit 5, never a hang -----------------------------


def _rehash(folder: Path) -> None:
    from dnnmrft_cli.identification.model_files import write_manifest

    write_manifest(folder)


def _deep_manifest(folder: Path) -> None:
    (folder / MANIFEST).write_text('{"files": ' + "[" * 100_000 + "]" * 100_000 + "}")


def _long_integer(folder: Path, name: str) -> None:
    text = (folder / name).read_text()
    (folder / name).write_text(text.replace("{", '{"n": ' + "7" * 5000 + ", ", 1))


def _fifo_network(folder: Path) -> None:
    (folder / "inner.safetensors").unlink()
    os.mkfifo(folder / "inner.safetensors")  # opening it to read would wait for a writer


@pytest.mark.parametrize(
    ("spoil", "message"),
    [
        (_deep_manifest, "is nested too deeply"),
        (lambda f: _long_integer(f, MANIFEST), "holds an integer of 5000 digits"),
        (
            lambda f: _long_integer(f, "inner_classes.json") or _rehash(f),
            "holds an integer of 5000 digits",
        ),
        (_fifo_network, "inner.safetensors is not a regular file"),
        (
            lambda f: (f / "lateral.safetensors").unlink() or (f / "lateral.safetensors").mkdir(),
            "lateral.safetensors is not a regular file",
        ),
    ],
    ids=[
        "manifest 100,000 deep",
        "5000 digits in the manifest",
        "5000 digits in a class table",
        "a pipe as a network",
        "a folder as a network",
    ],
)
def test_identify_refuses_model_files_that_are_none(installed, tmp_path, spoil, message):
    """In a subprocess: a hang would be killed at the limit and fail the test."""
    spoil(installed)
    result = subprocess.run(
        [sys.executable, "-m", "dnnmrft_cli", "identify", str(MRFT_BAG), "--models",
         str(installed), "--workspace", str(tmp_path / "ws")],
        capture_output=True, text=True, timeout=LIMIT_S, check=False,
    )  # fmt: skip
    line = one_error_line(result, 5)
    assert message in line
    assert not (tmp_path / "ws").exists()


@pytest.mark.parametrize("command", [["tune"], ["plan"]])
def test_a_workspace_file_with_a_5000_digit_integer_is_bad_input(tmp_path, command):
    ws = tmp_path / "ws"
    (ws / "identification").mkdir(parents=True)
    (ws / "identification" / "roll.json").write_text('{"schema": ' + "1" * 5000 + "}")
    line = one_error_line(run_in_process(*command, "--workspace", ws), 2)
    assert "holds an integer of 5000 digits, more than the 4300 read" in line


@pytest.mark.slow  # a real quick training (about a minute on 2 cores)
def test_a_real_quick_train_interrupted_at_the_manifest_leaves_the_models(installed, monkeypatch):
    """The whole pipeline ran; Ctrl-C at its last rename: the models are as they were."""
    before = snapshot(installed)
    done = _renames_then(monkeypatch, 5, _interrupt)  # 5 model files, then the manifest
    result = run_in_process("train", "--quick", "--output", installed)
    assert result.returncode == 130, result.stderr
    assert result.stderr.strip().splitlines()[-1] == "interrupted"
    assert done == ["card.md", "inner.safetensors", "inner_classes.json",
                    "lateral.safetensors", "lateral_classes.json"]  # fmt: skip
    assert snapshot(installed) == before
