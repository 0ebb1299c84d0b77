"""``json_files``' bounds that hold whatever the interpreter allows, and its race-free open."""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import pytest

from dnnmrft_cli import json_files
from dnnmrft_cli.errors import ModelFileError, WorkspaceError
from dnnmrft_cli.json_files import MAX_INTEGER_DIGITS, json_object, read_bounded


@pytest.fixture(params=[0, 100_000], ids=["no interpreter limit", "a high interpreter limit"])
def interpreter_digits(request):
    """``PYTHONINTMAXSTRDIGITS`` as a user may set it: no limit, or a high one."""
    before = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(request.param)
    yield request.param
    sys.set_int_max_str_digits(before)


@pytest.mark.parametrize("strict", [False, True])
@pytest.mark.parametrize("sign", ["", "-"])
def test_integers_are_read_up_to_the_bound_whatever_the_interpreter_allows(
    interpreter_digits, strict, sign
):
    most = sign + "7" * MAX_INTEGER_DIGITS
    assert json_object(f'{{"n": {most}}}', "f", strict=strict)["n"] == int(most)
    with pytest.raises(WorkspaceError) as info:
        json_object(f'{{"n": {sign}{"7" * 5000}}}', "f.json", WorkspaceError, strict=strict)
    assert str(info.value) == (
        f"f.json holds an integer of 5000 digits, more than the {MAX_INTEGER_DIGITS} read"
    )


def test_a_number_with_a_fraction_or_exponent_is_no_integer_and_not_bounded_so():
    # float conversion is linear in the length: nothing to bound beyond the file's size
    assert json_object('{"x": 1' + "0" * 5000 + ".5}", "f")["x"] == float("1" + "0" * 5000 + ".5")


def test_a_pipe_put_in_place_after_the_check_is_refused_without_waiting(tmp_path, monkeypatch):
    """Between ``stat`` and ``open`` the file becomes a pipe: the open does not wait."""
    path = tmp_path / "inner.safetensors"
    path.write_bytes(b"weights")
    real_open = os.open

    def swap_then_open(name, flags, *args):
        Path(name).unlink()
        os.mkfifo(name)
        return real_open(name, flags, *args)

    monkeypatch.setattr(json_files.os, "open", swap_then_open)
    found: list[BaseException] = []

    def read() -> None:
        try:
            read_bounded(path, "model file", ModelFileError)
        except ModelFileError as err:
            found.append(err)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout=30)
    assert found, "the read waited on the pipe"
    assert str(found[0]) == f"model file {path} is not a regular file"
