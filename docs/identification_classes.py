"""Classes of the seed's SOIPTD domain by joint cost, and how well they cover it.

Run: python docs/identification_classes.py [--per-axis N] [--samples M] [--seed S] [--beta-per-axis B]
Candidates: N log-spaced values per axis of T_prop [0.015, 0.3] s, T1 [0.2, 2] s and
tau [0.0005, 0.03] s; the classes are their greedy set cover at J* = 1.10; coverage is
measured on M processes drawn log-uniformly over the same box. Then the MRFT beta by
min-max over the optimal rules of a B-per-axis grid, against rules held at -0.73.
"""

from __future__ import annotations

import argparse
import itertools
import time

import numpy as np

from dnnmrft_cli.identification.classes import J_STAR, coverage, domain_classes
from dnnmrft_cli.identification.mrft_beta import choose_beta
from dnnmrft_cli.plant.models import InnerProcess

BOX = {"T_prop": (0.015, 0.3), "T1": (0.2, 2.0), "tau": (0.0005, 0.03)}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--per-axis", type=int, default=6)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--beta-per-axis", type=int, default=3)
    args = parser.parse_args()
    axes = [np.geomspace(lo, hi, args.per_axis) for lo, hi in BOX.values()]
    candidates = [
        InnerProcess(K=1.0, T_prop=float(a), T1=float(b), tau=float(c))
        for a, b, c in itertools.product(*axes)
    ]
    rng = np.random.default_rng(args.seed)
    draws = {k: np.exp(rng.uniform(np.log(lo), np.log(hi), args.samples)) for k, (lo, hi) in BOX.items()}
    samples = [
        InnerProcess(K=1.0, T_prop=float(draws["T_prop"][i]), T1=float(draws["T1"][i]), tau=float(draws["tau"][i]))
        for i in range(args.samples)
    ]
    start = time.perf_counter()
    classes = domain_classes(candidates)
    middle = time.perf_counter()
    measured = coverage(classes, samples)
    end = time.perf_counter()
    print(f"candidates: {len(candidates)} ({args.per_axis} per axis); classes at J* = {J_STAR}: {len(classes.members)}")
    print(f"coverage on {args.samples} random processes (seed {args.seed}): {100 * measured.covered:.1f} % within J*")
    print(f"worst joint cost to the best class: {measured.cost.max():.3f}; median {np.median(measured.cost):.3f}")
    print(f"time: classes {middle - start:.1f} s, coverage {end - middle:.1f} s")
    for k, p in enumerate(classes.processes):
        print(f"  class {k}: T_prop={p.T_prop:.4g} s, T1={p.T1:.4g} s, tau={p.tau:.4g} s")
    coarse = [np.geomspace(lo, hi, args.beta_per_axis) for lo, hi in BOX.values()]
    grid = [
        InnerProcess(K=1.0, T_prop=float(a), T1=float(b), tau=float(c))
        for a, b, c in itertools.product(*coarse)
    ]
    choice = choose_beta(grid)
    print(f"MRFT beta by min-max over {len(grid)} optimal rules: {choice.beta:.3f} "
          f"(worst deterioration {choice.worst_case:.3f}); rules held at {choice.fixed_beta}: "
          f"worst {choice.fixed_worst:.3f}")


if __name__ == "__main__":
    main()
