"""The seed's pipeline with DNN-MRFT identification: identify, tune, fly the figure-eight.

Run: python docs/identification_pipeline.py [--models DIR] [--attribute] [--refly]
     [--sensitivity] [--json | --write-doc [--label TEXT]]

``--models`` is a folder of models written by ``dnnmrft train`` (default: the installed
models, ``models/``). For each QDrone preset (``qdrone``: no payload; ``qdrone-payload``:
the re-identification of the seed's Flight 3) the library identifies the sample MRFT
flight ``samples/flights/<vehicle>_mrft.bag`` and tunes every identified loop
(:mod:`dnnmrft_cli.training.pipeline_check`), scores the gains' joint cost ``J`` on the
nominal and the effective true process (:mod:`dnnmrft_cli.training.pipeline_truth`) and
flies the 3 x 1.5 m figure-eight with them against gains tuned on the truth
(:func:`dnnmrft_cli.training.pipeline_run.run_pipeline`). This script prints that run's
tables, its JSON (``--json``), or rewrites the pipeline section of
``docs/paper-comparison.md`` from it (``--write-doc``, which runs every option;
``--label`` names the models there).

Targets (issue 9): ``J <= 1.05`` for every loop, on the effective process (what the
controller flies); RMSE within 10 % of that of the gains tuned on the effective process,
either way (``|ratio - 1| <= 0.1``).

Options: ``--attribute`` also flies the reference gains with the identified ones put in
for one group of loops at a time; ``--refly`` flies the x and y MRFT tests again with
the identified inner PDs (the seed's order: inner loops identified and tuned first) and
scores and flies that identification too; ``--sensitivity`` flies the reference gains
with the x and y PDs scaled by known factors (how the ``J`` and RMSE targets relate).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # one vehicle: the threads only wait

from dnnmrft_cli.loops import LATERAL_LOOPS
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.training.pipeline_check import (
    J_TARGET,
    RMSE_TOLERANCE,
    VEHICLES,
    SensitivityPoint,
)
from dnnmrft_cli.training.pipeline_run import (
    CostRow,
    FlightFacts,
    FlightRow,
    Report,
    run_pipeline,
    simulator_checks,
)

ROOT = Path(__file__).resolve().parents[1]
FLIGHTS = ROOT / "samples" / "flights"
DOC = ROOT / "docs" / "paper-comparison.md"
DOC_HEADING = "## DNN-MRFT identification of the QDrone samples (issue 9)"


# ----------------------------------------------------------------------- printing


def _process_text(process: InnerProcess | LateralProcess) -> str:
    values = process.to_dict()
    keys = ("K", "T_prop", "T1", "tau") if "T1" in values else ("K", "T2", "tau")
    return ", ".join(f"{k} {float(values[k]):.4g}" for k in keys)


def _f(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "-"
    return "inf" if math.isinf(value) else f"{value:.{digits}f}"


def print_costs(name: str, rows: Sequence[CostRow], title: str | None = None) -> None:
    """Markdown tables: parameters, then joint costs."""
    print(f"### {name}: {title or f'`samples/flights/{name}_mrft.bag`'}")
    print()
    print(
        "| loop | identified | true (preset, nominal) | seed table | class "
        "| abs(G) error at W0 / w_c, phase error at w_c (effective) |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        paper = _process_text(r.paper) if r.paper else "-"
        domain = "" if r.in_domain else " (out of domain)"
        errors = (
            f"{100 * r.magnitude_error_w0:+.1f} % / {100 * r.magnitude_error_wc:+.1f} %, "
            f"{r.phase_error_wc_deg:+.1f} deg"
        )
        print(
            f"| {r.loop} | {_process_text(r.identified)} | "
            f"{_process_text(r.nominal)} | {paper} | {r.class_id}{domain} | {errors} |"
        )
    print()
    print(
        "| loop | J nominal | J effective | J_casc nominal | J_casc effective "
        "| PM predicted / effective [deg] | J nominal of the effective optimum "
        "| J effective <= 1.05 |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        ok = r.j_effective <= J_TARGET
        print(
            f"| {r.loop} | {_f(r.j_nominal)} | {_f(r.j_effective)} | "
            f"{_f(r.j_cascade_nominal)} | {_f(r.j_cascade_effective)} | "
            f"{r.pm_predicted_deg:.2f} / {r.pm_effective_deg:.2f} | "
            f"{_f(r.j_nominal_of_effective_optimum)} | {'PASS' if ok else 'FAIL'} |"
        )
    for r in rows:
        for warning in r.warnings:
            print(f"* {r.loop}: {warning}")
    print()


def _cm(facts: FlightFacts) -> str:
    text = f"{100 * facts.rmse_plane_m:.2f}"
    if facts.status != "ok":
        text = facts.status
    if facts.saturation_s > 0:
        text += f" (rotors saturated {facts.saturation_s:.2f} s)"
    return text


def print_flights(rows: Sequence[FlightRow], title: str = "") -> None:
    """Markdown table of the figure-eights."""
    print(f"### Figure-eight 3 x 1.5 m, 8 s lap{title}")
    print()
    print(
        "| vehicle | RMSE identified [cm] | RMSE `flight_gains` (nominal) [cm] "
        "| RMSE tuned on effective [cm] | ratio to nominal-tuned | ratio to effective-tuned "
        "| within 10 % (effective) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ok = abs(r.ratio_effective - 1.0) <= RMSE_TOLERANCE
        print(
            f"| {r.vehicle} | {_cm(r.identified)} | {_cm(r.reference)} | "
            f"{_cm(r.effective_reference)} | {r.ratio:.3f} | "
            f"{r.ratio_effective:.3f} | {'PASS' if ok else 'FAIL'} |"
        )
    for r in rows:
        kp = r.x_kp
        print(
            f"* {r.vehicle}: the gains tuned on the effective process fly "
            f"{r.effective_over_nominal:.3f} x the RMSE of `flight_gains`; x PD kp "
            f"{kp[0]:.2f} identified, {kp[1]:.2f} nominal-tuned, {kp[2]:.2f} effective-tuned"
        )
    for r in rows:
        if r.vehicle_check:
            print(f"* {r.vehicle}: `dnnmrft simulate --gains` refuses: {r.vehicle_check}")
    print()


def print_simulator_checks(costs: Mapping[str, Sequence[CostRow]]) -> None:
    """Both truths against the simulator's response, at each loop's gain crossover."""
    print("### The nominal and the effective process against the simulator's response")
    print()
    print(
        "| vehicle | loop | w_c [rad/s] | phase error nominal [deg] "
        "| phase error effective [deg] | abs(G) error effective |"
    )
    print("|---|---|---|---|---|---|")
    for c in simulator_checks(costs):
        print(
            f"| {c.vehicle} | {c.loop} | {c.omega_rad_s:.2f} | "
            f"{c.phase_error_nominal_deg:+.3f} | "
            f"{c.phase_error_effective_deg:+.3f} | {c.magnitude_error_effective:+.2e} |"
        )
    print()


def print_report(report: Report) -> None:
    """Every table of ``report`` as markdown, and the verdict."""
    print(f"models: {report.models}, manifest sha256 {report.manifest_sha256}")
    print()
    for name, rows in report.costs.items():
        print_costs(name, rows)
    print_flights(report.flights)
    for name, ratios in report.attribution.items():
        text = ", ".join(f"{group} {ratio:.3f}" for group, ratio in ratios.items())
        print(f"* {name}: RMSE ratio with the identified gains of one group only: {text}")
    if report.attribution:
        print()
    title = "x and y re-flown with the identified inner PDs"
    for name, rows in report.refly_costs.items():
        print_costs(name, [r for r in rows if r.loop in LATERAL_LOOPS], title)
    if report.refly_flights:
        print_flights(report.refly_flights, f", {title}")
    print_simulator_checks(report.costs)
    if report.sensitivity:
        print("### The x and y PD of the true-parameter gains times c")
        print()
        print("| vehicle | c | J effective (y) | RMSE ratio |")
        print("|---|---|---|---|")
        for name, points in report.sensitivity.items():
            for p in points:
                print(f"| {name} | {p.c:g} | {p.j_effective:.4f} | {p.rmse_ratio:.3f} |")
        print()
    verdict = "PASS" if report.passed else "FAIL"
    print(f"worst J (effective) {report.worst_j:.4f} (target {J_TARGET}), worst RMSE ratio to "
          f"the effective-tuned gains {report.worst_ratio:.3f} "
          f"(target within {RMSE_TOLERANCE:.0%} of 1): {verdict}")  # fmt: skip


# ----------------------------------------------------------------------- the doc section


def _blocks(text: str) -> dict[str, list[str]]:
    """The printed report's sections, by their ``### `` heading."""
    out: dict[str, list[str]] = {}
    current: list[str] = []
    for line in text.splitlines():
        if line.startswith("### "):
            current = out.setdefault(line[4:], [])
        elif line.startswith("worst "):
            current = out.setdefault("verdict", [])
            current.append(line)
        else:
            current.append(line)
    return out


def _reflow(text: str) -> str:
    """Paragraphs and bullets wrapped at 90 columns; tables, code and headings as they are."""
    import textwrap

    merged: list[str] = []
    for line in text.splitlines():
        keep = not line.strip() or line.startswith(("|", "#", "    "))
        joins = merged and merged[-1] and not merged[-1].startswith(("|", "#", "    "))
        if not keep and joins and not line.startswith("* "):
            merged[-1] += " " + line.strip()
        else:
            merged.append(line)
    lines: list[str] = []
    for line in merged:
        if not line.strip() or line.startswith(("|", "#", "    ")):
            lines.append(line)
            continue
        indent = "  " if line.startswith("* ") else ""
        lines.extend(
            textwrap.wrap(
                line,
                90,
                subsequent_indent=indent,
                break_on_hyphens=False,
                break_long_words=False,
            )
        )
    return "\n".join(lines).rstrip() + "\n"


def _commit() -> str:
    import subprocess

    try:
        done = subprocess.run(  # noqa: S603 - a fixed command
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],  # noqa: S607
            capture_output=True, text=True, check=True, timeout=10,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return done.stdout.strip() or "unknown"


def doc_section(report: Report, label: str | None = None) -> str:
    """The section of ``docs/paper-comparison.md`` for ``report`` (every option's run).

    ``label`` names the models in the text (default: the installed ones or the folder).
    """
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        print_report(report)
    blocks = _blocks(buffer.getvalue())

    def table(title: str) -> str:
        return "\n".join(blocks[title]).strip("\n")

    def row(vehicle: str, loop: str, rows: Mapping[str, Sequence[CostRow]]) -> CostRow:
        return next(r for r in rows[vehicle] if r.loop == loop)

    def flight(vehicle: str, rows: Sequence[FlightRow]) -> FlightRow:
        return next(r for r in rows if r.vehicle == vehicle)

    def groups(vehicle: str) -> str:
        return ", ".join(f"{k} {v:.3f}" for k, v in report.attribution[vehicle].items())

    def scaled(vehicle: str, c: float) -> SensitivityPoint:
        return next(t for t in report.sensitivity[vehicle] if abs(t.c - c) < 1e-9)

    qdrone, payload = VEHICLES
    qp, qa, qx, qy = (row(qdrone, loop, report.costs) for loop in ("pitch", "altitude", "x", "y"))
    px, py = row(payload, "x", report.costs), row(payload, "y", report.costs)
    rx, ry = row(payload, "x", report.refly_costs), row(payload, "y", report.refly_costs)
    fq, fp = flight(qdrone, report.flights), flight(payload, report.flights)
    rfq, rfp = flight(qdrone, report.refly_flights), flight(payload, report.refly_flights)
    figure = blocks["Figure-eight 3 x 1.5 m, 8 s lap"]
    figure_table = "\n".join(line for line in figure if line.startswith("|"))
    figure_notes = "\n".join(
        line for line in figure if line.startswith("* ") and "tuned on the effective" in line
    )
    refusal = next(f.vehicle_check for f in report.flights if f.vehicle_check)
    q9, p9, q8, p8 = (
        scaled(qdrone, 0.9),
        scaled(payload, 0.9),
        scaled(qdrone, 0.8),
        scaled(payload, 0.8),
    )

    def ident(r: CostRow, key: str) -> float:
        return float(getattr(r.identified, key))

    def true(r: CostRow, key: str) -> float:
        return float(getattr(r.nominal, key))

    if label is None:
        installed = report.models.startswith("installed")
        label = "the installed models (`models/`)" if installed else f"`{report.models}`"
    text = DOC_TEMPLATE.format(
        models=label, digest=report.manifest_sha256, commit=_commit(),
        verdict=blocks["verdict"][0], simulator=table(
            "The nominal and the effective process against the simulator's response"
        ),
        qdrone=table(f"{qdrone}: `samples/flights/{qdrone}_mrft.bag`"),
        payload=table(f"{payload}: `samples/flights/{payload}_mrft.bag`"),
        figure_table=figure_table, figure_notes=figure_notes,
        groups_q=groups(qdrone), groups_p=groups(payload),
        sens=table("The x and y PD of the true-parameter gains times c"),
        j9q=q9.j_effective, j9p=p9.j_effective, r9q=q9.rmse_ratio, r9p=p9.rmse_ratio,
        j8q=q8.j_effective, j8p=p8.j_effective, r8q=q8.rmse_ratio, r8p=p8.rmse_ratio,
        refusal=refusal,
        pK=ident(qp, "K"), pT1=ident(qp, "T1"), tK=true(qp, "K"), tT1=true(qp, "T1"),
        pratio=ident(qp, "K") / ident(qp, "T1"), tratio=true(qp, "K") / true(qp, "T1"),
        aK=ident(qa, "K"), aT1=ident(qa, "T1"), taK=true(qa, "K"), taT1=true(qa, "T1"),
        pyT2=ident(py, "T2"), pxT2=ident(px, "T2"), ptT2=true(px, "T2"),
        xtau=1000 * ident(qx, "tau"), xtrue=1000 * true(qx, "tau"),
        xeff=1000 * float(qx.effective.tau), xphase=qx.phase_error_wc_deg,
        xj=qx.j_effective, xalone=report.attribution[qdrone]["x"],
        xK=ident(qx, "K"), xT2=ident(qx, "T2"), yK=ident(qy, "K"), yT2=ident(qy, "T2"),
        ytau=1000 * ident(qy, "tau"),
        g0=100 * py.magnitude_error_w0, g1=100 * ry.magnitude_error_w0,
        yj0=py.j_effective, yj1=ry.j_effective, rxj=rx.j_effective,
        rxphase=rx.phase_error_wc_deg, rq=rfq.ratio_effective, rp=rfp.ratio_effective,
        sq=fq.ratio_effective, sp=fp.ratio_effective,
    )  # fmt: skip
    return _reflow(text)


def write_doc(section: str, path: Path = DOC) -> None:
    """Replace the section in ``path`` (from its heading to the next ``## `` or the end)."""
    text = path.read_text(encoding="utf-8")
    start = text.find(DOC_HEADING)
    if start < 0:
        text = text.rstrip("\n") + "\n\n" + section
    else:
        end = text.find("\n## ", start + len(DOC_HEADING))
        rest = "" if end < 0 else text[end:]
        text = text[:start] + section.rstrip("\n") + ("\n" + rest if rest else "\n")
    path.write_text(text, encoding="utf-8")


DOC_TEMPLATE = """## DNN-MRFT identification of the QDrone samples (issue 9)

`python docs/identification_pipeline.py --attribute --refly --sensitivity [--models DIR]`
(about 50 s on this 2-core AMD EPYC machine at a load average of about 7; `--models`
defaults to the installed `models/`; `--write-doc` runs every option and rewrites this
section) runs the seed's pipeline on the simulated MRFT flights of `samples/flights/`:
`dnnmrft identify samples/flights/<vehicle>_mrft.bag` (roll, pitch, altitude, x, y)
into a fresh workspace, `dnnmrft tune --workspace` (every identified loop, the default
structures: PD inner loops, PD_in/PD_out for x and y), then the 3 x 1.5 m figure-eight
in 8 s with those gains, against the same flight (the sample figure-eight's seed) with
gains tuned on the true process. `tests/identification/test_pipeline.py` holds the
targets (slow, against the shipped models) and the checks of the scoring below.

Measured with {models}, manifest sha256 `{digest}...`, at commit {commit}. The run's
verdict line:

    {verdict}

### What "true" means: the nominal and the effective process

`J` is the ISE (unit step, exact, `tuning.ise`) of the identified gains on the TRUE
linear process over the ISE of the optimal gains `dnnmrft tune` gives for that process
(the gains in the log's units, so a gain error counts). For x and y the process is the
true cascade with the inner loop as flown by the pipeline (the true attitude process
closed by the identified inner PD), against the optimal outer PD for that cascade (as
`dnnmrft evaluate` scores lateral loops); `J_casc` is the whole cascade (both identified
PDs) against both loops tuned on the truth.

Two truths. *Nominal*: the preset's hover linearisation (for roll and y the seed's
Table MRFT_OAC_results; its delays already hold the vehicle's measurement delays:
inner `tau` = motor + attitude delay, lateral `tau` = position - attitude delay,
altitude motor + position delay). *Effective*: the loop as the flight controller flies
it, which also holds its sampling, each command held for one controller period: +1 ms
(half of 2 ms) for roll and pitch (500 Hz), +2 ms for altitude (250 Hz), and +1 ms for
x and y, `(T_out - T_in) / 2`: their command is held 4 ms, but the inner loop it drives
samples it every 2 ms and that half period is already in the inner process. The
simulator agrees: its small-signal response at each loop's crossover
(`dnnmrft_cli.sim.linearisation.measured_response`, 60 periods; table below) is within a
few hundredths of a degree of the effective process and tenths of a degree to 2 deg off
the nominal one. Half an outer period for x and y, as the simulator's own
`sampled_model_response` models the lateral loops (the inner hold, then the lateral
command held a whole outer period), is 1 ms too much: the inner loop's half period
counts twice there. A test also holds the effective `J` of the nominal-tuned roll PD
within 0.003 of a time-domain simulation of the PD sampled at 500 Hz, for both vehicles.
So the target is held on the effective process; the nominal `J` is printed beside it,
with the `J` that a *perfect* identification of the effective process scores on the
nominal one (the nominal `J <= 1.05` is out of reach of a correct identification where
that exceeds 1.05). `J` below 1 means the gains leave the 20 deg phase-margin box on the
true loop (the predicted / true phase margins are printed).

{simulator}

### QDrone, no payload (`samples/flights/qdrone_mrft.bag`)

{qdrone}

### QDrone with payload (`samples/flights/qdrone-payload_mrft.bag`, the re-identification of Flight 3)

{payload}

### The figure-eight with the identified gains (the seed's Flights 1 and 3)

Altitude flies its identification tuned in the phase-margin box the reference flight's
altitude has (`dnnmrft tune --loop altitude --pm 45`, the simulator's support loops),
so that the flights differ by the identification only; yaw is not in the MRFT flights
and flies the same gains in all. Two references, as for `J`: `flight_gains` (tuned on
the nominal linearisation: what the samples fly; these flights reproduce the samples'
recorded RMSE, checked against `samples/flights/manifest.json`), and the gains tuned on
the effective process, which a perfect identification of the loop as flown gives.
**The target is held against the second**: the gains tuned on the effective process are
softer and fly the figure-eight worse than `flight_gains` (the notes under the table), so
against `flight_gains` a correct identification of what the logs hold cannot meet
"within 10 %" on the QDrone (tested).

{figure_table}

{figure_notes}

* **Which loops cost it** (`--attribute`: `flight_gains` with the identified gains of one
  group put in, RMSE ratio to `flight_gains`): QDrone {groups_q}; payload {groups_p}.
* **The RMSE target is much tighter than the `J` target for x and y** (`--sensitivity`:
  the x/y PDs of `flight_gains` times a factor `c`, no identification; RMSE ratio to
  `flight_gains`). The figure-eight's tracking error scales about as the inverse of the
  outer gain, while the step ISE is flat around its optimum: a PD 10 % too soft costs `J`
  {j9q:.4f} / {j9p:.4f} (QDrone / payload) but {r9q:.3f} / {r9p:.3f} times the RMSE, 20 %
  too soft `J` {j8q:.4f} / {j8p:.4f} and {r8q:.3f} / {r8p:.3f}; a stiffer PD lowers the
  RMSE while `J` rises. RMSE within 10 % needs the outer gains within about 7-8 %
  (interpolated), i.e. the cascade's `|G|` and phase at the crossover nearly right.

{sens}

* **`dnnmrft simulate --gains` checks that a gains file was tuned for the vehicle flown**
  by the frequency response near the tuned loop's crossover (magnitude within 1.5 x,
  phase within 20 deg at 0.5, 1 and 2 times it), not parameter by parameter: an
  identified model matches near the test and crossover frequencies, not in its
  parameters (below). Where an identified loop is refused, e.g. "{refusal}", the CLI path
  of this pipeline (`dnnmrft simulate --gains W/tuning/*.json`) stops there; the script
  flies the gains through the library with the check off.

### What the identification gets right and wrong here

* **Parameters are not recovered one by one**, only the response near the test and
  crossover frequencies: QDrone pitch K {pK:.1f} / T1 {pT1:.3f} s (true {tK:.0f} / {tT1:.4f}
  s; at the crossover the process is nearly `K / (T1 s)`, so K / T1 is what counts:
  {pratio:.0f} against {tratio:.0f}), altitude K {aK:.2f} / T1 {aT1:.3f} s (true {taK:.2f} /
  {taT1:.3f} s), payload lateral T2 {pyT2:.2f} (y) and {pxT2:.2f} s (x) (true {ptT2:.0f} s).
  Where the phase at the crossover is off, so are the tuned gains: QDrone x has `tau`
  {xtau:.1f} ms (true {xtrue:.1f} ms, {xeff:.1f} ms effective) and a phase error of
  {xphase:+.1f} deg at its crossover (`J` {xj:.4f}, RMSE ratio {xalone:.3f} with it alone).
* **x and y differ** although the vehicle's x and y dynamics are the same (QDrone x: K
  {xK:.2f}, T2 {xT2:.2f} s, `tau` {xtau:.1f} ms; y: K {yK:.2f}, T2 {yT2:.2f} s, `tau`
  {ytau:.1f} ms).
* **Truths outside the training domain**: the payload roll/pitch `T1` 0.1938 s is under
  the inner box's 0.2 s, its altitude `T1` 5 s over 2 s, and its lateral `T2` 6 s is the
  lateral box's edge.
* **The inner loop of the lateral tests.** Identification models a lateral test as flown
  with the PD `dnnmrft tune` gives the *identified* inner process; the sample flights fly
  their x/y tests with the PD tuned on the *true* inner dynamics. `--refly` flies the x/y
  tests again with the identified inner PDs (the seed's order): the payload y model's
  `|G|` error at the test frequency goes from {g0:+.1f} % to {g1:+.1f} % and its `J` from
  {yj0:.4f} to {yj1:.4f}; the payload x `J` is {rxj:.4f} (phase error {rxphase:+.1f} deg at
  its crossover); RMSE ratio to the effective-tuned gains {rq:.3f} (QDrone) and {rp:.3f}
  (payload), against {sq:.3f} and {sp:.3f} from the samples.
"""


def main(argv: list[str] | None = None) -> int:
    """Parse the options, run, print the tables (or JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=None, help="models folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--attribute", action="store_true", help="RMSE per loop group")
    parser.add_argument(
        "--refly", action="store_true", help="also fly x/y MRFT with the identified inner PDs"
    )
    parser.add_argument(
        "--sensitivity", action="store_true", help="J and RMSE of scaled true x/y gains"
    )
    parser.add_argument(
        "--write-doc", action="store_true",
        help="every option, and the section of docs/paper-comparison.md rewritten",
    )  # fmt: skip
    parser.add_argument("--label", default=None, help="what to call the models in the doc")
    args = parser.parse_args(argv)
    if args.write_doc:
        args.attribute = args.refly = args.sensitivity = True
    report = run_pipeline(
        args.models, FLIGHTS,
        attribute=args.attribute, refly=args.refly, sensitivity=args.sensitivity,
    )  # fmt: skip
    if args.write_doc:
        write_doc(doc_section(report, args.label))
        print(f"{DOC}: section '{DOC_HEADING[3:]}' written")
    elif args.json:
        print(report.to_json(indent=1))
    else:
        print_report(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
