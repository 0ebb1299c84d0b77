# ruff: noqa: T201 - a script: it prints what it wrote
"""Regenerate the golden values the tests compare with: ``python tests/golden/regenerate.py``.

``tests/golden/samples.json``: for every sample flight log in ``samples/flights/`` (as
listed in its ``manifest.json``), what :func:`dnnmrft_cli.logs.extract.read_log` decodes
from it with the ``dnnmrft`` profile, per channel: the sample count, the first and last
time, and the minimum, maximum, mean and root mean square of the values.
``tests/test_samples.py`` checks the logs against these within :data:`TOLERANCES`
instead of against the files' bytes, which depend on the versions of the libraries that
wrote them (rosbags, mcap, bz2, zstd) and so change from one machine to the next.

Rerun it after ``python samples/make_samples.py`` has rewritten the logs (both write
only when asked; review the diff before committing). ``--check`` compares without
writing and exits 1 on a difference.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
MANIFEST = SAMPLES / "flights" / "manifest.json"
GOLDEN = Path(__file__).resolve().parent / "samples.json"
SCHEMA = "dnnmrft.golden.samples/1"

#: Sample counts are exact; every other number may differ by ``abs + rel * |golden|``.
#: The logs hold numbers rounded to 4 decimals, so decoding them is exact and only the
#: summation order of mean and rms (numpy's pairwise sums, SIMD width) differs between
#: machines, by ~1e-15 relative; moving one sample by one rounding step (1e-4) moves the
#: mean of the longest log (5125 samples) by 2e-8, far above these.
TOLERANCES = {"rel": 1e-9, "abs": 1e-9}

STATS = ("t_first", "t_last", "min", "max", "mean", "rms")


def channel_stats(t: np.ndarray, values: np.ndarray) -> dict[str, Any]:
    """Sample count and :data:`STATS` of one decoded channel."""
    v = np.asarray(values, dtype=float)
    return {
        "samples": int(v.size),
        "t_first": float(t[0]),
        "t_last": float(t[-1]),
        "min": float(np.min(v)),
        "max": float(np.max(v)),
        "mean": float(np.mean(v)),
        "rms": float(math.sqrt(float(np.mean(v * v)))),
    }


def log_stats(path: Path) -> dict[str, dict[str, Any]]:
    """Per-channel statistics of the log at ``path``, decoded with the ``dnnmrft`` profile."""
    from dnnmrft_cli.logs.extract import read_log
    from dnnmrft_cli.logs.profiles import load_profile

    channels = read_log(str(path), load_profile("dnnmrft")).channels
    return {name: channel_stats(c.t, c.values) for name, c in sorted(channels.items())}


def sample_paths() -> list[str]:
    """Paths (relative to ``samples/``) of every log in the samples' manifest."""
    manifest = json.loads(MANIFEST.read_text(encoding="utf-8"))
    return [f["path"] for flight in manifest["flights"] for f in flight["files"]]


def golden() -> dict[str, Any]:
    """The golden file's content, computed from the logs as they are now."""
    return {
        "schema": SCHEMA,
        "generator": "tests/golden/regenerate.py",
        "tolerances": {"samples": "exact", **TOLERANCES},
        "logs": {path: log_stats(SAMPLES / path) for path in sample_paths()},
    }


def differences(expected: dict[str, Any], actual: dict[str, Any]) -> list[str]:
    """What differs between two golden contents, beyond :data:`TOLERANCES`."""
    out = []
    if set(expected["logs"]) != set(actual["logs"]):
        out.append(f"logs: {sorted(expected['logs'])} != {sorted(actual['logs'])}")
    for path in sorted(set(expected["logs"]) & set(actual["logs"])):
        want, got = expected["logs"][path], actual["logs"][path]
        if set(want) != set(got):
            out.append(f"{path}: channels {sorted(want)} != {sorted(got)}")
        for name in sorted(set(want) & set(got)):
            if want[name]["samples"] != got[name]["samples"]:
                out.append(
                    f"{path} {name}: {got[name]['samples']} samples, golden {want[name]['samples']}"
                )
            for stat in STATS:
                a, b = got[name][stat], want[name][stat]
                if not abs(a - b) <= TOLERANCES["abs"] + TOLERANCES["rel"] * abs(b):
                    out.append(f"{path} {name} {stat}: {a!r}, golden {b!r}")
    return out


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) ``tests/golden/samples.json``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a difference")
    args = parser.parse_args(argv)
    fresh = golden()
    if args.check:
        problems = differences(json.loads(GOLDEN.read_text(encoding="utf-8")), fresh)
        for line in problems:
            print(line)
        print(f"{GOLDEN.relative_to(ROOT)}: {len(problems)} differences")
        return 1 if problems else 0
    GOLDEN.write_text(json.dumps(fresh, indent=1) + "\n", encoding="utf-8")
    n = sum(len(c) for c in fresh["logs"].values())
    print(f"wrote {GOLDEN.relative_to(ROOT)}: {len(fresh['logs'])} logs, {n} channels")
    return 0


if __name__ == "__main__":
    sys.exit(main())
