"""Study: where an evaluation sample's CPU time goes.

``python benchmarks/evaluation_time.py --loop inner|lateral --samples 1,2,3``

Runs the given held-out samples of ``dnnmrft evaluate`` (seed 9, the installed models)
one after the other in this process, and prints per sample its CPU time and that of the
calls inside it: the identifications, and each ``tune`` by loop and kind (``robust``:
over the identification's model sets; ``nominal``: on the point model with its bounds;
``plain``: no set, the identification's own tuning among them). What is left is the
flights, the truth's optima and margins, and the baseline. Sample 0 is best left out
(it carries the first call's compilation).
"""

from __future__ import annotations

import argparse
import collections
import functools
import time
from collections.abc import Callable
from typing import Any

from dnnmrft_cli.training import evaluation_lateral as lateral
from dnnmrft_cli.training import evaluation_run as er
from dnnmrft_cli.training import evaluation_samples as es
from dnnmrft_cli.training.evaluation import EVALUATION_SEED, NORMALISING_BETA
from dnnmrft_cli.tuning import results

SPENT: collections.defaultdict[str, float] = collections.defaultdict(float)
CALLS: collections.Counter[str] = collections.Counter()


def _kind(args: tuple[Any, ...], kwargs: dict[str, Any]) -> str:
    has_set = any(kwargs.get(k) is not None for k in ("uncertainty", "inner_uncertainty"))
    kind = "plain" if not has_set else ("nominal" if kwargs.get("nominal") else "robust")
    return f"tune {args[0]} {kind}"


def _timed(module: Any, name: str, key: Callable[..., str]) -> None:
    call = getattr(module, name)

    @functools.wraps(call)
    def timed(*args: Any, **kwargs: Any) -> Any:
        label = key(args, kwargs)
        start = time.process_time()
        try:
            return call(*args, **kwargs)
        finally:
            SPENT[label] += time.process_time() - start
            CALLS[label] += 1

    setattr(module, name, timed)


def main() -> None:
    """Print each sample's times (module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--loop", choices=("inner", "lateral"), default="inner")
    parser.add_argument("--samples", default="1,2,3")
    args = parser.parse_args()
    indices = [int(i) for i in args.samples.split(",")]
    _timed(results, "tune", _kind)
    for module in (es, lateral):
        _timed(module, "_identify", lambda *_: "identify")
    models = er._models(None)  # noqa: SLF001
    identifier = er._identifier(models)  # noqa: SLF001
    tables = (models.inner_table, models.lateral_table)
    specs = es.draw_samples(args.loop, max(indices) + 1, EVALUATION_SEED, NORMALISING_BETA)
    for index in indices:
        SPENT.clear()
        CALLS.clear()
        start = time.process_time()
        sample = er.evaluate_sample(specs[index], identifier, tables)
        total = time.process_time() - start
        parts = ", ".join(f"{k} {v:.1f} s ({CALLS[k]})" for k, v in sorted(SPENT.items()))
        rest = total - sum(SPENT.values())
        print(f"sample {index}: {total:.1f} s: {parts}; the rest {rest:.1f} s {sample.failure}")


if __name__ == "__main__":
    main()
