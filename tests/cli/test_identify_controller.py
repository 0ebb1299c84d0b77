"""``identify --controller-rate``: the rate of the controller that flew the test.

The fit finds the process's delay plus the test's hold, half a controller period
(docs/identification.md); the rate given decides the hold taken out, the log's own
(here the sample profile's 500 Hz) otherwise.
"""

from __future__ import annotations

import json

import pytest

from dnnmrft_cli.cli.app import main

BAG = "samples/flights/qdrone_mrft.bag"


def _roll(capsys, tmp_path, *extra: str) -> dict:
    capsys.readouterr()
    code = main(["identify", BAG, "--loop", "roll", "--workspace", str(tmp_path), "--json",
                 *extra])  # fmt: skip
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)["loops"][0]


@pytest.mark.slow
def test_the_rate_given_sets_the_hold_taken_out_of_the_delay(capsys, tmp_path):
    own = _roll(capsys, tmp_path / "a")
    faster = _roll(capsys, tmp_path / "b", "--controller-rate", "roll=1000")
    assert own["test_rate_hz"] == 500.0  # the sample profile's, not the 125 Hz log's
    assert own["test_hold_s"] == pytest.approx(1e-3)
    assert faster["test_hold_s"] == pytest.approx(5e-4)
    # the same fit, the hold counted once: the process delays differ by the holds'
    gap = faster["process"]["tau"] - own["process"]["tau"]
    assert gap == pytest.approx(5e-4, rel=1e-6)


@pytest.mark.parametrize("bad", ["abc", "0.1", "roll=500,roll=500", "q=100"])
def test_a_bad_rate_is_one_line_and_exit_2(capsys, tmp_path, bad):
    capsys.readouterr()
    code = main(["identify", BAG, "--workspace", str(tmp_path), "--controller-rate", bad])
    err = capsys.readouterr().err
    assert code == 2
    assert len([line for line in err.splitlines() if line.startswith("error:")]) == 1
    assert not (tmp_path / "identification").exists()
