"""A workspace filled the way a user fills it, for the report tests (html and rrd)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"


@pytest.fixture(scope="session")
def filled(tmp_path_factory) -> Path:
    """Identify the sample MRFT flight, tune, replay the sample figure-eight."""
    space = tmp_path_factory.mktemp("ws")
    for args in (
        ("identify", SAMPLES / "qdrone_mrft.bag"),
        ("tune",),
        ("replay", SAMPLES / "qdrone_figure8.bag", "--structure", "pd-pd"),
    ):
        result = run_in_process(*args, "--workspace", space)
        assert result.returncode == 0, result.stderr
    return space
