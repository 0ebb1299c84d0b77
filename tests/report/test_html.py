"""``dnnmrft report html``: one self-contained page from the workspace's results.

The page is built from a workspace filled the way a user fills it (identify the sample
MRFT flight, tune, replay the sample figure-eight), then checked as text (one copy of
plotly.js, every figure's data block, escaping) and, where Debian's chromium is there,
in the browser: loaded from file:// with every request off the machine refused, no
console error, every figure drawn.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pytest

from tests.cli.test_cli import run_in_process

SAMPLES = Path(__file__).resolve().parents[2] / "samples" / "flights"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-headless-shell")
NASTY = "</script><script>alert(1)</script>"


@pytest.fixture(scope="module")
def page(filled, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("out") / "report.html"
    result = run_in_process("report", "html", "-o", out, "--workspace", filled, "--json")
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def test_the_page_holds_every_section_and_one_plotly(page):
    out, summary = page
    text = out.read_text(encoding="utf-8")
    assert summary["schema"] == "dnnmrft.report/1"
    assert summary["bytes"] == len(text.encode("utf-8"))
    for section in ("Logs", "Loop roll", "Loop pitch", "Loop altitude", "Loop x", "Loop y",
                    "Flight", "Replay"):  # fmt: skip
        assert section in summary["sections"]
        assert f"<h2>{section}</h2>" in text
    assert text.count("plotly.js v") == 1  # the library's banner: inlined once
    assert len(re.findall(r'<div class="fig" id="fig-\d+">', text)) == summary["figures"]
    # Per loop: the cycle, Bode and Nyquist; the flight and the replay add theirs.
    assert summary["figures"] >= 5 * 3 + 2
    assert "<script src" not in text  # nothing to fetch
    assert "<link" not in text


def test_the_page_stays_small(page):
    _, summary = page
    figures = summary["bytes"] - 4.9e6  # plotly.js
    assert figures / summary["figures"] < 0.15e6


def test_log_strings_are_escaped(tmp_path):
    # A CSV column is a "topic": a user-controlled string that reaches the page.
    log = tmp_path / "nasty.csv"
    rows = [f"t,x,y,z,x_ref,y_ref,z_ref,{NASTY}"]
    rows += [f"{0.01 * i:.2f},{0.001 * i:.4f},0,1,{0.001 * i:.4f},0,1,0" for i in range(400)]
    log.write_text("\n".join(rows) + "\n")
    space = tmp_path / "ws"
    replayed = run_in_process("replay", log, "--vehicle", "qdrone", "--workspace", space)
    assert replayed.returncode == 0, replayed.stderr
    out = tmp_path / "report.html"
    result = run_in_process("report", "html", "-o", out, "--workspace", space)
    assert result.returncode == 0, result.stderr
    text = out.read_text(encoding="utf-8")
    assert NASTY not in text
    assert "&lt;/script&gt;&lt;script&gt;alert(1)&lt;/script&gt;" in text


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("CI"), reason="no chromium here")
def test_the_page_renders_offline_in_a_browser(page):
    from playwright.sync_api import sync_playwright

    out, summary = page
    errors: list[str] = []
    left: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"],
        )  # fmt: skip
        view = browser.new_page(viewport={"width": 1200, "height": 900})

        def route(r):
            if r.request.url.startswith("file://"):
                r.continue_()
            else:
                left.append(r.request.url)
                r.abort()

        view.route("**/*", route)
        view.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        view.on("pageerror", lambda e: errors.append(str(e)))
        view.goto(out.as_uri())
        view.wait_for_function(
            "document.querySelectorAll('div.fig .main-svg').length >= "
            "document.querySelectorAll('div.fig').length",
            timeout=60_000,
        )
        drawn = view.evaluate(
            "Array.from(document.querySelectorAll('div.fig')).map("
            "d => d.querySelectorAll('.scatterlayer .trace').length)"
        )
        browser.close()
    assert errors == []
    assert left == []
    assert len(drawn) == summary["figures"]
    assert all(n > 0 for n in drawn), drawn


@pytest.mark.slow  # about 5 s on 2 cores
def test_a_tuning_with_a_tradeoff_adds_its_curve(filled, tmp_path):
    space = tmp_path / "ws"
    shutil.copytree(filled, space)
    tuned = run_in_process("tune", "--loop", "y", "--tradeoff", "1.2,1.5,2", "--workspace", space)
    assert tuned.returncode == 0, tuned.stderr
    out = tmp_path / "r.html"
    assert run_in_process("report", "html", "-o", out, "--workspace", space).returncode == 0
    text = out.read_text(encoding="utf-8")
    assert "Robustness trade-off of the y loop" in text
    assert "Robustness trade-off of the x loop" not in text
    # Both curves of the seed's Fig. PerfGM, and the tuning's own point on them.
    assert "RMSE increase (figure-eight 3 x 1.5 m in 8 s)" in text
    assert "this tuning (ISE increase)" in text
    assert "this tuning (RMSE increase)" in text
