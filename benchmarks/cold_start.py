"""Benchmark: cold start of the CLI, each command a fresh process (Python start included).

``python benchmarks/cold_start.py`` runs, round after round, a bare interpreter
(``python -c pass``), the baseline ``python -c "import typer, numpy"`` (what any typer
CLI on numpy pays before doing anything), and the three commands:

* ``dnnmrft --help``;
* ``dnnmrft tune --loop roll --process K=68,T_prop=0.064,T1=0.2494,tau=0.0009 --no-save``;
* ``dnnmrft inspect samples/flights/qdrone_mrft.bag``.

Every round runs each of them once, in the same order, so that a change in load hits
all of them; one untimed round first warms the file cache and the bytecode. It prints
the min and the median wall time of each, the ratio of the median to the baseline's
median and the difference over it, and PASS/FAIL against the absolute targets
(``tune`` <= 0.8 s, ``inspect`` <= 1.0 s, on the median) of issue 8, which are times on
the project's 2-core machine: so it prints the machine (``lscpu`` model name, cores) and
the load average at the start and at the end. On a loaded machine the medians are
inflated; the differences over the baseline say what the command itself costs. With
``--other-tree FOLDER`` it also times ``tune`` on the ``dnnmrft_cli`` package in FOLDER
(an older commit, say) in the same rounds: a before/after comparison. The exit code is 0
unless ``--check`` is given and a target is missed.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = "samples/flights/qdrone_mrft.bag"
ROLL = "K=68,T_prop=0.064,T1=0.2494,tau=0.0009"
BASELINE = "import typer, numpy"
#: Absolute targets [s] (issue 8, section 4), on the median of the runs.
TARGETS = {"tune": 0.8, "inspect": 1.0}


def cli() -> list[str]:
    """The installed ``dnnmrft`` script beside this interpreter, else ``python -m``."""
    script = Path(sys.executable).with_name("dnnmrft")
    return [str(script)] if script.exists() else [sys.executable, "-m", "dnnmrft_cli"]


@dataclass(frozen=True)
class Command:
    name: str
    argv: list[str]
    #: Where it runs, and a folder put first on ``PYTHONPATH`` (another package tree).
    cwd: Path = ROOT
    tree: Path | None = None

    def environment(self) -> dict[str, str] | None:
        if self.tree is None:
            return None
        return {**os.environ, "PYTHONPATH": str(self.tree)}


def other_tree(tree: Path) -> Command:
    """``tune`` run on the ``dnnmrft_cli`` package in ``tree`` (e.g. an older commit's).

    The installed ``dnnmrft`` script with ``tree`` first on ``PYTHONPATH``, run from
    ``tree``; refused unless that process really imports the package from ``tree``.
    """
    tree = tree.resolve()
    if not tree.is_dir():
        msg = f"{tree} is not a folder"
        raise SystemExit(msg)
    probe = subprocess.run(
        [sys.executable, "-c", "import dnnmrft_cli; print(dnnmrft_cli.__file__)"],
        cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        check=False,
    )
    if not probe.stdout.strip().startswith(str(tree)):
        msg = f"{tree} holds no dnnmrft_cli package that Python imports ({probe.stderr.strip()})"
        raise SystemExit(msg)
    argv = [*cli(), "tune", "--loop", "roll", "--process", ROLL, "--no-save"]
    return Command(f"tune ({tree.name})", argv, cwd=tree, tree=tree)


def commands() -> list[Command]:
    dnnmrft = cli()
    return [
        Command("bare interpreter", [sys.executable, "-c", "pass"]),
        Command("baseline", [sys.executable, "-c", BASELINE]),
        Command("--help", [*dnnmrft, "--help"]),
        Command("tune", [*dnnmrft, "tune", "--loop", "roll", "--process", ROLL, "--no-save"]),
        Command("inspect", [*dnnmrft, "inspect", SAMPLE]),
    ]


class CommandFailedError(Exception):
    """A timed command exited non-zero: its time means nothing."""


def run_once(command: Command) -> float:
    """Wall time of one fresh process; raises :class:`CommandFailedError` when it fails."""
    start = time.perf_counter()
    done = subprocess.run(  # noqa: S603 - our own interpreter and CLI
        command.argv,
        cwd=command.cwd,
        env=command.environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        check=False,
    )
    elapsed = time.perf_counter() - start
    if done.returncode != 0:
        lines = done.stderr.decode(errors="replace").strip().splitlines() or ["(no message)"]
        msg = f"{command.name} exited {done.returncode}: {lines[-1]}"
        raise CommandFailedError(msg)
    return elapsed


def time_rounds(todo: list[Command], runs: int) -> tuple[dict[str, list[float]], dict[str, str]]:
    """One untimed round (file cache, bytecode), then ``runs`` timed rounds.

    Returns the times of each command and, for each one that failed, why; a command that
    fails is not run again.
    """
    failed: dict[str, str] = {}
    times: dict[str, list[float]] = {c.name: [] for c in todo}
    for timed in [False] + [True] * max(runs, 1):
        for command in todo:
            if command.name in failed:
                continue
            try:
                elapsed = run_once(command)
            except CommandFailedError as err:
                failed[command.name] = str(err)
                continue
            if timed:
                times[command.name].append(elapsed)
    return times, failed


def machine() -> str:
    """``lscpu``'s model name and the number of cores."""
    model = "unknown CPU"
    lscpu = shutil.which("lscpu")
    if lscpu is not None:
        out = subprocess.run([lscpu], capture_output=True, text=True, check=False).stdout  # noqa: S603
        for line in out.splitlines():
            if line.startswith("Model name:"):
                model = line.split(":", 1)[1].strip()
    return f"{model}, {os.cpu_count()} cores"


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--runs", type=int, default=9, help="timed rounds (9)")
    parser.add_argument("--check", action="store_true", help="exit 1 if a target is missed")
    parser.add_argument(
        "--other-tree",
        type=Path,
        help="also time tune on the dnnmrft_cli package in this folder, in the same rounds"
        " (e.g. an older commit: git archive COMMIT dnnmrft_cli | tar -x -C FOLDER)",
    )
    args = parser.parse_args(argv)

    todo = commands()
    if args.other_tree is not None:
        todo.append(other_tree(args.other_tree))
    print("Cold start: each command a fresh process, wall time including Python start.")
    print(f"machine: {machine()}; Python {sys.version.split()[0]}")
    print(f"load average at start: {load()}")
    times, failed = time_rounds(todo, args.runs)
    todo = [c for c in todo if c.name not in failed]
    end_load = load()

    if "baseline" in failed:
        raise SystemExit(failed["baseline"])
    base = statistics.median(times["baseline"])
    print(f"\n{len(times['baseline'])} rounds; baseline = python -c {BASELINE!r}")
    print(f"  {'':<18}{'min':>9}{'median':>9}{'/ baseline':>12}{'- baseline':>12}")
    for command in todo:
        values = times[command.name]
        median = statistics.median(values)
        print(
            f"  {command.name:<18}{min(values):8.3f}s{median:8.3f}s"
            f"{median / base:11.2f}x{median - base:+11.3f}s"
        )
    for name, why in failed.items():
        print(f"  {name:<18}not timed: {why}")
    print(f"load average at end: {end_load}")
    passed = []
    for name, target in TARGETS.items():
        if name in failed:
            passed.append(False)
            print(f"  FAIL  {name}: not timed, {failed[name]}")
            continue
        median = statistics.median(times[name])
        ok = median <= target
        passed.append(ok)
        print(
            f"  {'PASS' if ok else 'FAIL'}  {name} median {median:.3f} s <= {target:g} s "
            f"({median / base:.2f}x the baseline, {median - base:+.3f} s over it)"
        )
    return 1 if args.check and not all(passed) else 0


if __name__ == "__main__":
    sys.exit(main())
