"""Opening a log: what is refused before anything reads it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dnnmrft_cli.logs import base
from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.extract import read_log
from dnnmrft_cli.logs.profiles import load_profile
from dnnmrft_cli.logs.registry import MAGIC, detect_format, open_log
from tests.logs.guard import time_guard

PROFILE = load_profile("dnnmrft")


def test_a_named_pipe_is_refused_at_once(tmp_path: Path) -> None:
    fifo = tmp_path / "flight.log"
    os.mkfifo(fifo)
    with time_guard(5.0), pytest.raises(LogError, match="is a named pipe, not a log file") as err:
        read_log(str(fifo), PROFILE)
    assert "\n" not in str(err.value)


def test_a_device_is_refused() -> None:
    with pytest.raises(LogError, match="is a device, not a log file"):
        detect_format(Path("/dev/null"))


def test_a_directory_that_is_not_a_bag_is_refused(tmp_path: Path) -> None:
    with pytest.raises(LogError, match="not a ROS2 bag"):
        open_log(tmp_path)


def test_a_file_over_the_size_limit_is_refused_before_reading(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "big.ulg"
    path.write_bytes(MAGIC["ulog"] + bytes(2000))
    monkeypatch.setattr(base, "MAX_LOG_BYTES", 1000)
    with pytest.raises(LogError, match=r"big.ulg is 1.96 KiB; logs of up to 1000 bytes are read"):
        detect_format(path)
    from dnnmrft_cli.logs.ulog import UlogReader

    with pytest.raises(LogError, match="bytes are read"), UlogReader(path):
        pass


def test_the_default_limit_is_4_gib() -> None:
    assert base.MAX_LOG_BYTES == 4 * 2**30


def test_every_magic_is_recognised(tmp_path: Path) -> None:
    for name, magic in MAGIC.items():
        path = tmp_path / f"x.{name}"
        path.write_bytes(magic + bytes(64))
        assert detect_format(path) == name
