"""``tune``/``margins`` with the controller the gains fly on: the flags, the notes, the file.

The margins must be those of the sampled loop (``tuning.margins`` with that controller,
itself checked against python-control in tests/tuning/test_margins_as_flown.py), the
choice kept with the tuning, and every bad value one error line with exit 2.
"""

from __future__ import annotations

import json

import pytest

from dnnmrft_cli.cli.app import main
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import DigitalController
from dnnmrft_cli.plant.models import InnerProcess
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.tuning.margins import stability_margins
from dnnmrft_cli.tuning.results import Tuning

ROLL = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
LATERAL = ["--loop", "y", "--process", "K=9.81,T2=1.1,tau=0.005", "--inner", ROLL]


def _run(capsys, *args: str) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--controller-rate", "abc"], "--controller-rate: not a number of Hz"),
        (["--controller-rate", "0.5"], "a rate must lie in [1, 100000] Hz"),
        (["--controller-rate", "roll=500,roll=250"], "'roll' is given twice"),
        (["--controller-rate", "q=500"], "no loop 'q' here"),
        (["--derivative", "guess"], "--derivative must be one of measured, difference"),
        (["--derivative", "difference"], "needs a controller rate for the roll loop"),
        (["--confidence", "1"], "--confidence must lie strictly between 0.5 and 1"),
        (["--confidence", "0.5"], "--confidence must lie strictly between 0.5 and 1"),
        (["--controller-rate", "20"], "too slow for the roll loop"),
    ],
)
def test_bad_controller_options_are_one_line_and_exit_2(capsys, extra, message):
    code, _, err = _run(capsys, "tune", "--loop", "roll", "--process", ROLL, "--no-save", *extra)
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert code == 2
    assert len(errors) == 1
    assert message in errors[0]
    assert "Traceback" not in err


def test_a_cascade_needs_both_rates(capsys):
    code, _, err = _run(capsys, "tune", *LATERAL, "--controller-rate", "roll=500", "--no-save")
    assert code == 2
    assert "give the y rate with --controller-rate" in err


def test_the_tuning_is_that_of_the_sampled_loop_and_keeps_its_controller(capsys, tmp_path):
    code, out, err = _run(
        capsys, "tune", "--loop", "roll", "--process", ROLL, "--controller-rate", "250",
        "--derivative", "difference", "--workspace", str(tmp_path), "--json",
    )  # fmt: skip
    assert code == 0, err
    assert "note: roll controller: 250 Hz, difference derivative (--controller-rate)" in err
    tuning = Tuning.from_dict(json.loads(out))
    controller = DigitalController(250.0, "difference")
    assert tuning.controller == controller
    process = InnerProcess.from_spec(ROLL)
    flown = stability_margins(GriddedLoop(process, controller=controller), tuning.gains)
    assert tuning.margins.gain_margin == pytest.approx(flown.gain_margin, rel=1e-9)
    assert tuning.margins.phase_margin_deg == pytest.approx(20.0, abs=0.06)  # the floor, flown
    saved = Tuning.from_json((tmp_path / "tuning" / "roll.json").read_text())
    assert saved.controller == controller


def test_without_a_rate_the_continuous_pid_is_used_and_said(capsys):
    code, out, err = _run(capsys, "tune", "--loop", "roll", "--process", ROLL, "--no-save")
    assert code == 0
    assert "roll controller: continuous (no rate known" in err
    assert "continuous" in out


def test_margins_of_the_same_gains_drop_as_the_controller_slows(capsys):
    gm = []
    for rate in ("2000", "500", "100"):
        code, out, err = _run(
            capsys, "margins", "--loop", "roll", "--process", ROLL, "--gains",
            "kp=1.5102,kd=0.17045", "--controller-rate", rate, "--json",
        )  # fmt: skip
        assert code == 0, err
        gm.append(json.loads(out)["margins"]["gain_margin"])
    assert gm[0] > gm[1] > gm[2]
    process = InnerProcess.from_spec(ROLL)
    expected = stability_margins(
        GriddedLoop(process, controller=DigitalController(100.0)), PidGains(1.5102, 0.0, 0.17045)
    )
    assert gm[2] == pytest.approx(expected.gain_margin, rel=1e-9)


def test_a_sampled_cascade_tunes_both_loops_at_their_rates(capsys):
    code, out, err = _run(
        capsys, "tune", *LATERAL, "--controller-rate", "roll=500,y=250", "--no-save", "--json"
    )
    assert code == 0, err
    tuning = Tuning.from_dict(json.loads(out))
    assert tuning.controller == DigitalController(250.0)
    assert tuning.inner is not None
    assert tuning.inner.controller == DigitalController(500.0)
    assert tuning.margins.stable


def test_a_differenced_derivative_is_refused_for_an_autopilot_log(capsys, tmp_path):
    from dnnmrft_cli.identification.identify_log import IdentificationRecord
    from dnnmrft_cli.workspace import Workspace

    ws = Workspace(tmp_path / "ws")
    ws.write_identification(
        IdentificationRecord("roll", InnerProcess.from_spec(ROLL), profile="px4")
    )
    args = ["tune", "--loop", "roll", "--workspace", str(ws.root), "--no-save"]
    code, _, err = _run(capsys, *args, "--controller-rate", "800", "--derivative", "difference")
    assert code == 2
    assert "PX4's controllers feed a measured rate" in err
    code, _, err = _run(capsys, *args, "--controller-rate", "800", "--derivative", "measured")
    assert code == 0, err
