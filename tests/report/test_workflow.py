"""What the report workflow gathers, and what it does not do again.

The workspace filled as a user fills it (``conftest.filled``): each log is read once,
without an MRFT segment search, with the profile its identification used; a log whose
bytes changed since is a warning naming it; a log no longer there is a note. The
figures' numbers are checked against independent computations: the open loop against
python-control's transfer functions (and its margins against the stored ones), the
identified model's MRFT cycle against the stored segment's period and amplitude.
"""

from __future__ import annotations

import ast
import shutil
from collections import Counter
from dataclasses import replace
from pathlib import Path

import control
import numpy as np
import pytest

from dnnmrft_cli.logs.log_file import log_reference
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.tuning.loop import GriddedLoop
from dnnmrft_cli.workflows.report import gather, report_html, report_rrd
from dnnmrft_cli.workspace import Workspace
from tests.cli.test_cli import run_in_process

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples" / "flights"
try:
    import rerun  # noqa: F401
except ImportError:
    HAVE_RERUN = False
else:
    HAVE_RERUN = True


def _relocated(filled: Path, tmp_path: Path) -> tuple[Path, Path]:
    """The filled workspace's identifications, made from a copy of the MRFT flight's CSV.

    The same flight logged as CSV (``samples/make_samples.py`` writes both); the records
    name the copy and its sha256, as ``identify`` of the copy would.
    """
    log = tmp_path / "logs" / "mrft.csv"
    log.parent.mkdir()
    shutil.copyfile(SAMPLES / "qdrone_mrft.csv", log)
    records, _ = Workspace.of(filled).identifications()
    space = Workspace.of(tmp_path / "ws")
    reference = log_reference(log)
    for record in records.values():
        space.write_identification(replace(record, log=reference))
    return space.root, log


@pytest.fixture
def counted_reads(monkeypatch):
    """Calls of ``read_channels`` (by path and profile) and of the log readers; any segment
    search or full inspection during the report fails the test."""
    from dnnmrft_cli.mrft import inspection, segments

    reads: Counter[tuple[str, str | None]] = Counter()
    opened: Counter[str] = Counter()
    read_channels, open_log = inspection.read_channels, inspection.open_log

    def counting_read(path, profile=None, **kw):
        reads[(str(path), profile)] += 1
        return read_channels(path, profile, **kw)

    def counting_open(path, **kw):
        opened[str(path)] += 1
        return open_log(path, **kw)

    def no_search(*args, **kw):
        msg = "the report searched a log for MRFT segments again"
        raise AssertionError(msg)

    monkeypatch.setattr(inspection, "read_channels", counting_read)
    monkeypatch.setattr(inspection, "open_log", counting_open)
    for module, name in ((inspection, "inspect_log"), (inspection, "find_log_segments"),
                         (segments, "find_log_segments"), (segments, "find_segments")):  # fmt: skip
        monkeypatch.setattr(module, name, no_search)
    return reads, opened


@pytest.mark.slow  # about 5 s on 2 cores
def test_each_log_is_read_once_without_a_segment_search(filled, tmp_path, counted_reads):
    reads, opened = counted_reads
    records, _ = Workspace.of(filled).identifications()
    profiles = {r.profile for r in records.values()}
    assert profiles == {"dnnmrft"}  # what identify read the bag with
    mrft, figure8 = str(SAMPLES / "qdrone_mrft.bag"), str(SAMPLES / "qdrone_figure8.bag")
    page = report_html(filled, tmp_path / "r.html")
    # The identified log with its identification's profile; the replayed one (identified
    # by nothing) picked from the log, as the replay read it.
    assert reads == {(mrft, "dnnmrft"): 1, (figure8, None): 1}
    assert opened == {mrft: 1, figure8: 1}
    assert page.warnings == ()
    assert page.notes == ()
    assert page.figures >= 5 * 3 + 2
    if HAVE_RERUN:
        reads.clear()
        opened.clear()
        recording = report_rrd(filled, tmp_path / "f.rrd")
        assert reads == {(mrft, "dnnmrft"): 1, (figure8, None): 1}
        assert opened == {mrft: 1, figure8: 1}
        assert recording.segments == 5  # the stored segments, one per identified loop


@pytest.mark.slow  # about 4 s on 2 cores
def test_a_changed_log_is_a_warning_naming_it(filled, tmp_path):
    space, log = _relocated(filled, tmp_path)
    assert gather(space).warnings == ()
    lines = log.read_text().splitlines(keepends=True)
    lines[-1] = lines[-1].replace(",", "0,", 1)  # the last time written 33.9920: new bytes
    log.write_text("".join(lines))
    out = tmp_path / "changed.html"
    result = run_in_process("report", "html", "-o", out, "--workspace", space, "--quiet")
    assert result.returncode == 0, result.stderr
    warning = [line for line in result.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warning) == 1, result.stderr
    assert (
        f"warning: the log {log} has changed since the roll, pitch, altitude, x and y "
        "identifications (its sha256 is not the stored one)"
    ) in warning[0]
    assert "drawn as it is now" in warning[0]
    text = out.read_text(encoding="utf-8")
    assert f"warning: the log {log} has changed" in text
    # Still drawn: every loop's measured cycle is on the page.
    assert text.count("MRFT limit cycle of the ") == 5


def test_a_log_no_longer_there_is_a_note(filled, tmp_path):
    space, log = _relocated(filled, tmp_path)
    log.unlink()
    view = gather(space)
    assert view.warnings == ()
    assert view.notes == (f"the log {log} is no longer there: its summary and series are left out",)
    assert view.logs == {str(log): None}
    assert all(loop.cycle is None and loop.open_loop is not None for loop in view.loops)
    page = report_html(space, tmp_path / "r.html")
    assert page.notes == view.notes
    assert "Loop roll" in page.sections


def test_hand_entered_identifications_are_reported_without_a_log(tmp_path):
    view = gather(ROOT / "samples" / "qdrone")
    assert [loop.loop for loop in view.loops] == ["roll", "y"]
    roll = view.loops[0]
    assert roll.parameters == pytest.approx({"K": 68.0, "T_prop": 0.064, "T1": 0.2494,
                                             "tau": 0.0009}, rel=1e-9)  # fmt: skip
    assert (roll.in_domain, roll.cycle, roll.log) == (None, None, None)
    assert view.logs == {}
    page = report_html(ROOT / "samples" / "qdrone", tmp_path / "r.html")
    assert "Loop y" in page.sections


def _soiptd(p, w):
    """``K exp(-tau s) / (s (T_prop s + 1)(T1 s + 1))`` by python-control, the delay apart."""
    g = control.tf([p.K], [p.T_prop * p.T1, p.T_prop + p.T1, 1.0, 0.0])
    return g(1j * w) * np.exp(-1j * w * p.tau)


def _pid(gains, w):
    return control.tf([gains.kd, gains.kp, gains.ki], [1.0, 0.0])(1j * w)


@pytest.fixture(scope="module")
def view(filled):
    return gather(filled)


def test_the_open_loop_is_python_controls_and_gives_the_stored_margins(filled, view):
    tunings = {t.loop: t for t in Workspace.of(filled).tunings().values()}
    assert [loop.loop for loop in view.loops] == ["roll", "pitch", "altitude", "x", "y"]
    for loop in view.loops:
        tuning, response = tunings[loop.loop], loop.open_loop
        assert response is not None
        assert loop.gains is not None
        w = response.w
        if tuning.controller.sampled:
            # the loop as its digital controllers fly it (python-control's c2d agrees with
            # these paths: tests/plant/test_loop_paths.py, tests/tuning/test_margins_as_flown.py)
            plant = tuning.process
            if tuning.inner is not None:
                plant = LateralCascade(
                    tuning.inner.process, tuning.inner.gains, plant, tuning.inner.controller
                )
            assert w[-1] < tuning.controller.nyquist_rad_s
            expected = GriddedLoop(plant, controller=tuning.controller).open_loop_at(
                tuning.gains, w
            )
        elif tuning.inner is None:
            expected = _pid(tuning.gains, w) * _soiptd(tuning.process, w)
        else:  # the inner loop closed with its PD, derivative on the measurement
            inner = _soiptd(tuning.inner.process, w)
            closed = tuning.inner.gains.kp * inner / (1 + _pid(tuning.inner.gains, w) * inner)
            p = tuning.process
            outer = control.tf([p.K], [p.T2, 1.0, 0.0])(1j * w) * np.exp(-1j * w * p.tau)
            expected = _pid(tuning.gains, w) * closed * outer
        scale = np.abs(expected)
        assert np.all(np.abs(response.response - expected) <= 1e-9 * scale), loop.loop
        np.testing.assert_allclose(response.magnitude_db, 20 * np.log10(scale), rtol=0,
                                   atol=1e-9 * np.max(np.abs(response.magnitude_db)))  # fmt: skip
        wrapped = (response.phase_deg - np.degrees(np.angle(expected)) + 180) % 360 - 180
        assert np.max(np.abs(wrapped)) < 1e-6
        assert abs(response.phase_deg[0] + 90) < 180  # unwrapped from near -90 deg
        near = response.nyquist
        assert np.all(np.hypot(near.x, near.y) < 6.0)
        assert near.x.size > 10
        gm, pm, w_pc, w_gc = control.margin(control.frd(expected, w))
        g = loop.gains
        assert gm == pytest.approx(g.gain_margin, rel=1e-3), loop.loop
        assert pm == pytest.approx(g.phase_margin_deg, rel=1e-3), loop.loop
        assert w_gc == pytest.approx(g.gain_crossover_rad_s, rel=1e-3), loop.loop
        assert w_pc == pytest.approx(g.phase_crossover_rad_s, rel=1e-3), loop.loop
        assert g.gain_margin_db == pytest.approx(20 * np.log10(gm), rel=1e-3)


def _crossings(t, e):
    """Times where ``e`` crosses zero upwards (linear between samples)."""
    up = np.flatnonzero((e[:-1] < 0) & (e[1:] >= 0))
    return t[up] + (t[up + 1] - t[up]) * (-e[up]) / (e[up + 1] - e[up])


def _df_period(record, beta):
    """The describing function's MRFT period of a lateral record's cascade [s]."""
    identified = record.identified
    inner = identified.tuning.inner
    w = np.logspace(-1, 3, 40_000)
    g_in = _soiptd(inner.process, w)
    closed = inner.gains.kp * g_in / (1 + _pid(inner.gains, w) * g_in)
    p = identified.process
    outer = control.tf([p.K], [p.T2, 1.0, 0.0])(1j * w) * np.exp(-1j * w * p.tau)
    phase = np.unwrap(np.angle(closed * outer))
    target = -np.pi + np.arcsin(beta)
    k = np.flatnonzero((phase[:-1] > target) & (phase[1:] <= target))[0]
    crossing = w[k] + (w[k + 1] - w[k]) * (phase[k] - target) / (phase[k] - phase[k + 1])
    return 2 * np.pi / crossing


def test_the_model_cycle_is_the_identified_models_mrft_cycle(filled, view):
    records, _ = Workspace.of(filled).identifications()
    for loop in view.loops:
        segment = records[loop.loop].identified.mrft
        cycle = loop.cycle
        assert cycle is not None
        assert cycle.model is not None, loop.loop
        # The measured window: half a second before the segment to its end.
        assert cycle.t[0] >= segment.t_start - 0.5 - 0.01
        assert cycle.t[-1] <= segment.t_end
        assert np.isfinite(cycle.command).all()
        model = cycle.model
        e = model.y - segment.setpoint
        period = float(np.mean(np.diff(_crossings(model.x, e))))
        amplitude = (e.max() - e.min()) / 2
        # Drawn over the last steady cycles of the measured one, from its upward crossing
        # 3.5 periods before the end (to a model step and a log sample).
        after = segment.t_end - 3.5 * segment.period_s
        measured = _crossings(cycle.t, cycle.output - segment.setpoint)
        first = measured[measured >= after][0]
        step = float(np.median(np.diff(cycle.t))) + float(np.median(np.diff(model.x)))
        assert _crossings(model.x, e)[0] == pytest.approx(first, abs=step), loop.loop
        assert model.x[-1] <= segment.t_end
        if loop.loop in ("x", "y"):
            # The lateral model closes its inner loop with the gains tuned on the
            # identified inner process, not those flown in the sample (a known gap of
            # the identification): its cycle is some 9 % shorter than the measured one.
            # It is the cascade's own: the describing function's period at the logged
            # beta (phase -pi + asin(beta)), which the well-filtered cascade follows.
            assert period == pytest.approx(segment.period_s, rel=0.12)
            assert period == pytest.approx(_df_period(records[loop.loop], segment.beta), rel=0.03)
            continue
        # The simulator's cycle of the identified inner model: the logged test's.
        assert period == pytest.approx(segment.period_s, rel=0.03), loop.loop
        assert amplitude == pytest.approx(segment.amplitude, rel=0.06), loop.loop


def test_report_imports_no_workspace_mrft_or_tuning():
    """report/ renders: it imports the root modules and itself, nothing else of the package
    (not the workspace, not mrft, not tuning; not even for type checking)."""
    allowed = {"errors", "loops", "printable", "progress", "serialise", "staging", "report"}
    for path in sorted((ROOT / "dnnmrft_cli" / "report").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for name in names:
                parts = name.split(".")
                if parts[0] == "dnnmrft_cli":
                    assert parts[1:2] in ([a] for a in allowed), f"{path.name} imports {name}"
