"""The class tables of both domains: classes by joint cost, their coverage, the betas, timing.

Run: python docs/identification_classes.py [--inner-per-axis N] [--lateral-per-axis L]
     [--beta-per-axis B] [--samples M] [--lateral-samples S] [--seed SEED] [--quick]
     [--workers W] [--skip-inner-beta]
Inner candidates: N log-spaced values per axis of T_prop [0.015, 0.3] s, T1 [0.2, 2] s,
tau [0.0005, 0.03] s, covered greedily at J* = 1.10; coverage on M processes drawn
log-uniformly over the box. The inner MRFT beta by min-max over a 3-per-axis grid's
optimal rules, against rules held at -0.73. Lateral, per inner class: the beta by
min-max over a B-per-axis grid of T2 [0.2, 6] s, tau [0.0005, 0.15] s (or -0.73 where
as good), L per axis candidates covered at 1.05, coverage at J* = 1.10 on S random
lateral processes per inner class. Times are those of build_inner_table and
build_lateral_table (the class tables `dnnmrft train` builds, s_k simulations included,
W processes for the lateral groups); coverage is timed apart.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dnnmrft_cli.identification.class_table import ClassTable
from dnnmrft_cli.identification.domains import INNER_BOX
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.training.class_table_build import (
    QUICK,
    Simulator,
    build_inner_table,
    build_lateral_table,
)
from dnnmrft_cli.training.classes import J_STAR, Classes, coverage
from dnnmrft_cli.training.lateral_classes import LateralGroup, group_coverage
from dnnmrft_cli.training.mrft_beta import choose_beta


def inner_part(
    args: argparse.Namespace, rng: np.random.Generator, simulator: Simulator
) -> tuple[ClassTable, float]:
    start = time.perf_counter()
    inner = build_inner_table(per_axis=args.inner_per_axis, simulator=simulator)
    seconds = time.perf_counter() - start
    found = inner.groups[0].found
    if not isinstance(found, Classes):
        raise TypeError(found)
    print(
        f"inner: {args.inner_per_axis**3} candidates ({args.inner_per_axis} per axis); "
        f"classes at J* = {J_STAR}: {len(inner.classes)}; build {seconds:.1f} s"
    )
    start = time.perf_counter()
    measured = coverage(found, INNER_BOX.inner_processes(INNER_BOX.sample(rng, args.samples)))
    print(
        f"  coverage on {args.samples} random inner processes (seed {args.seed}): "
        f"{100 * measured.covered:.1f} % within J*, worst {measured.cost.max():.3f}, "
        f"median {np.median(measured.cost):.3f} ({time.perf_counter() - start:.1f} s)"
    )
    for c in inner.classes:
        p = c.process
        lags = ", ".join(f"{n}={float(getattr(p, n)):.4g}" for n in ("T_prop", "T1", "tau"))
        print(
            f"  class {c.id}: {lags}; W0={c.W0:.4g} rad/s, period {c.period_s:.4g} s, s={c.s:.4f}"
        )
    if not args.skip_inner_beta:
        choice = choose_beta(INNER_BOX.inner_processes(INNER_BOX.grid(3)))
        print(
            f"  inner beta by min-max over 27 optimal rules: {choice.beta:.3f} (worst "
            f"{choice.worst_case:.3f}); rules held at -0.73: worst {choice.fixed_worst:.3f}"
        )
    return inner, seconds


def lateral_part(
    args: argparse.Namespace, inner: ClassTable, rng: np.random.Generator, simulator: Simulator
) -> tuple[ClassTable, float]:
    start = time.perf_counter()
    lateral = build_lateral_table(
        inner,
        per_axis=args.lateral_per_axis,
        beta_per_axis=args.beta_per_axis,
        beta=-0.73 if args.quick else None,
        workers=args.workers,
        simulator=simulator,
    )
    seconds = time.perf_counter() - start
    print(
        f"lateral: {args.lateral_per_axis**2} candidates per inner class; "
        f"{len(lateral.classes)} classes in all; build {seconds:.1f} s"
    )
    worst, covered, total = [], 0.0, 0
    for group in lateral.groups:
        found = group.found
        if not isinstance(found, LateralGroup):
            raise TypeError(found)
        b = found.beta
        start = time.perf_counter()
        cov = group_coverage(found, rng, args.lateral_samples, J_STAR)
        covered += cov.covered * args.lateral_samples
        total += args.lateral_samples
        worst.append(cov.cost.max())
        print(
            f"  inner class {group.inner_class}: beta {b.beta:.3f} "
            f"({'kept -0.73' if b.kept_fixed else 'min-max'}; min-max {b.choice.beta:.3f} worst "
            f"{b.choice.worst_case:.3f}, held -0.73 worst {b.choice.fixed_worst:.3f}); "
            f"{len(group.classes)} classes; coverage {100 * cov.covered:.0f} % within J*, worst "
            f"{cov.cost.max():.3f}, median {np.median(cov.cost):.3f} "
            f"({time.perf_counter() - start:.1f} s)"
        )
    print(
        f"lateral coverage over all inner classes: {100 * covered / total:.1f} % of {total}, "
        f"worst {max(worst):.3f}"
    )
    return lateral, seconds


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--inner-per-axis", type=int, default=8)
    parser.add_argument("--lateral-per-axis", type=int, default=12)
    parser.add_argument("--beta-per-axis", type=int, default=3)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--lateral-samples", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="the quick tables of train --quick")
    parser.add_argument("--skip-inner-beta", action="store_true")
    parser.add_argument("--workers", type=int, default=2, help="processes for the lateral groups")
    args = parser.parse_args()
    np.seterr(all="ignore")
    if args.quick:
        args.inner_per_axis, args.lateral_per_axis = QUICK.inner_per_axis, QUICK.lateral_per_axis
        args.workers = 1  # as build_tables(quick=True)
    rng = np.random.default_rng(args.seed)
    simulator: Simulator = simulate_mrft
    inner, t_inner = inner_part(args, rng, simulator)
    lateral, t_lateral = lateral_part(args, inner, rng, simulator)
    s_in = [c.s for c in inner.classes]
    s_lat = [c.s for c in lateral.classes]
    print(
        f"s_k: inner {min(s_in):.3f}..{max(s_in):.3f}, lateral {min(s_lat):.3f}..{max(s_lat):.3f} "
        f"(describing function pi/4 = {np.pi / 4:.3f})"
    )
    print(
        f"class tables: inner {t_inner:.1f} s + lateral {t_lateral:.1f} s = {t_inner + t_lateral:.1f} s"
    )


if __name__ == "__main__":
    main()
