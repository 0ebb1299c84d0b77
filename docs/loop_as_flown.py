"""The QDrone's lateral cascade as its controllers fly it: paths against the continuous one.

Run: python docs/loop_as_flown.py

Prints, for the seed's QDrone roll and y processes (Table MRFT_OAC_results) with the
inner PD ``kp = 1.5102``, ``kd = 0.17045``, the flown proportional path of the lateral loop
(:func:`dnnmrft_cli.plant.sampled_cascade.cascade_paths`) divided by the continuous
cascade ``G_in,cl G_out``, at 2, 5 and 20 rad/s, for a few pairs of rates; then the time
of one ``loop_paths`` call on the tuner's grid (``controller_grid``) of a cascade whose
inner loop runs at 1 kHz with a 30 ms delay (best of 5 x 20 calls; a one-off figure of
the machine it runs on). Quoted in ``docs/tuning.md``, "The loop as flown".
"""

from __future__ import annotations

import functools
import timeit

import numpy as np

from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.digital import Derivative, DigitalController
from dnnmrft_cli.plant.loop_paths import controller_grid, loop_paths
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess

ROLL = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.0009)
Y = LateralProcess(K=1.1516, T2=1.1629, tau=0.0005)
INNER_PD = PidGains(1.5102, 0.0, 0.17045)
PAIRS: list[tuple[float, float, Derivative]] = [
    (500.0, 250.0, "measured"),
    (500.0, 250.0, "difference"),
    (1000.0, 250.0, "measured"),
    (1000.0, 1000.0, "measured"),
    (1000.0, 50.0, "measured"),
]


def main() -> None:
    """Print the path table and the timing."""
    omega = np.array([2.0, 5.0, 20.0])
    continuous = LateralCascade(ROLL, INNER_PD, Y).frequency_response(omega)
    print("| inner | outer | inner derivative | phase (deg) at 2 / 5 / 20 rad/s | gain |")
    print("| --- | --- | --- | --- | --- |")
    for inner_hz, outer_hz, derivative in PAIRS:
        cascade = LateralCascade(ROLL, INNER_PD, Y, DigitalController(inner_hz, derivative))
        path = loop_paths(cascade, DigitalController(outer_hz), omega).proportional
        ratio = path / continuous
        phase = " / ".join(f"{x:+.2f}" for x in np.degrees(np.angle(ratio)))
        gain = " / ".join(f"{x:.4f}" for x in np.abs(ratio))
        print(f"| {inner_hz:g} Hz | {outer_hz:g} Hz | {derivative} | {phase} | {gain} |")
    slow_inner = InnerProcess(K=68.0, T_prop=0.064, T1=0.2494, tau=0.03)
    for outer_hz in (250.0, 50.0):
        cascade = LateralCascade(slow_inner, PidGains(0.5, 0.0, 0.06), Y, DigitalController(1000.0))
        outer = DigitalController(outer_hz)
        grid = controller_grid(cascade, outer)
        call = functools.partial(loop_paths, cascade, outer, grid)
        best = min(timeit.repeat(call, number=20, repeat=5))
        print(
            f"1 kHz inner (30 ms delay), {outer_hz:g} Hz outer: {grid.size} frequencies, "
            f"{best / 20 * 1e3:.1f} ms a call"
        )


if __name__ == "__main__":
    main()
