"""Benchmark: what the models consistent with a test add to ``identify``.

``python benchmarks/model_set_time.py [--runs N]`` identifies the five loops of
``samples/flights/qdrone_mrft.bag`` (its inspection read once) ``N`` times in this
process and times, inside it, every call of
:func:`dnnmrft_cli.identification.uncertainty.model_set`: the medians of the whole
identification and of the sets' share (docs/identification.md, "The models consistent
with a test"). ``benchmarks/identify_cold.py`` times the cold command.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path
from typing import Any

from dnnmrft_cli.identification import identify
from dnnmrft_cli.identification.identify_log import identify_log
from dnnmrft_cli.mrft.inspection import inspect_log

BAG = Path(__file__).resolve().parents[1] / "samples" / "flights" / "qdrone_mrft.bag"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    models = identify.IdentificationModels.load()
    inspection = inspect_log(BAG)
    real = getattr(identify, "model_set")  # noqa: B009 - the name the module calls
    spent: list[float] = []

    def timed(*a: Any, **k: Any) -> Any:
        start = time.perf_counter()
        out = real(*a, **k)
        spent.append(time.perf_counter() - start)
        return out

    setattr(identify, "model_set", timed)  # noqa: B010
    totals, shares = [], []
    for _ in range(args.runs):
        spent.clear()
        start = time.perf_counter()
        found = identify_log(inspection, models=models)
        totals.append(time.perf_counter() - start)
        shares.append(sum(spent))
    total, share = statistics.median(totals), statistics.median(shares)
    with_set = sum(entry.uncertainty is not None for entry in found.loops)
    print(
        f"{len(found.loops)} loops ({with_set} with a set): identification {total:.3f} s,"
        f" the sets {1e3 * share:.1f} ms ({100 * share / total:.2f} %), medians of {args.runs}"
    )


if __name__ == "__main__":
    main()
