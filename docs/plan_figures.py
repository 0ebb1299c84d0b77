"""The figures of docs/plan.md: plan checked against a flown MRFT test and the law.

Run: python docs/plan_figures.py
1. The simulated QDrone MRFT flight of samples/flights/qdrone_mrft.bag (nonlinear
   simulator, h and beta -0.73 known) is inspected; plan is asked for the amplitude each
   loop oscillated at and gives back an h and a period, printed beside the flown ones
   (x and y through the QDrone's roll and pitch, identified as class 0 of a lateral table
   whose beta is -0.73 and law 10 samples at 250 Hz, the flight's).
2. Each inner loop's planned test is flown for min_test_s on the linear process under the
   planned law, and the segment finder measures its amplitude and steady cycles.
3. The scale s against the describing function's pi/4, and the time of one plan.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from dnnmrft_cli.identification.class_table import ClassEntry, ClassGroup, ClassTable, Law
from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.identification.model_files import write_manifest
from dnnmrft_cli.mrft.inspection import inspect_log
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.segments import find_segments
from dnnmrft_cli.mrft.simulator import simulate_mrft
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import LateralProcess
from dnnmrft_cli.sim.vehicle import PRESETS
from dnnmrft_cli.training.class_table_build import write_class_table
from dnnmrft_cli.workflows.plan import plan
from dnnmrft_cli.workspace import Workspace

FLIGHT = Path(__file__).resolve().parents[1] / "samples" / "flights" / "qdrone_mrft.bag"
#: No class tables: the law of the simulator's flights (docs/plan.md).
NO_MODELS = Path("/nonexistent-models")


def _workspace(folder: Path) -> tuple[Workspace, Path]:
    linear = PRESETS["qdrone"].linear_parameters()
    ws = Workspace(folder / "ws")
    for inner in ("roll", "pitch"):
        ws.write_identification(IdentificationRecord(inner, linear.loop(inner), class_id=0))
    models = folder / "models"
    models.mkdir()
    pd = PidGains(1.0, 0.0, 0.1)
    entry = ClassEntry(
        0, LateralProcess(K=1.0, T2=1.0, tau=0.01), 5.0, 1.2, 0.7, {"pd": pd, "pid": pd}
    )
    group = ClassGroup(0, -0.73, pd, (entry,), np.ones((1, 1)))
    flown_law = Law(0.02, 10, 250.0)  # the flight's: 10 samples at the 250 Hz position rate
    write_class_table(
        ClassTable("lateral", 1.1, flown_law, (group,)), models / "lateral_classes.json"
    )
    write_manifest(models)
    return ws, models


def main() -> None:
    """Print the three figures."""
    with tempfile.TemporaryDirectory() as tmp:
        ws, models = _workspace(Path(tmp))
        print("1. loop: flown h -> planned h (error); flown period -> planned period (error)")
        for s in inspect_log(str(FLIGHT)).usable_segments:
            (p,) = plan(s.loop, ws, target_amplitude=s.amplitude, models=models).loops
            print(
                f"   {s.loop:8s} h {s.h:.4g} -> {p.h:.4g} ({100 * (p.h / s.h - 1):+.1f} %); "
                f"period {s.period_s:.4f} -> {p.period_s:.4f} s "
                f"({100 * (p.period_s / s.period_s - 1):+.1f} %)"
            )
    print("2. loop: planned test through the segment finder (amplitude / target, cycles)")
    for loop in ("roll", "pitch", "yaw", "altitude"):
        (p,) = plan(loop, models=NO_MODELS).loops
        law = MrftParameters(p.beta, p.h, hold_time_s=p.hold_s, confirm_samples=p.confirm_samples)
        response = simulate_mrft(p.process, law, 1 / p.controller_rate_hz, p.min_test_s)
        (segment,) = find_segments(response.t, response.u, response.y)
        print(
            f"   {loop:8s} {p.min_cycles} cycles, {p.min_test_s:.2f} s: amplitude "
            f"{segment.amplitude / p.target_amplitude:.4f} of the target, "
            f"{segment.n_cycles} steady cycles of {segment.cycles.n_cycles}"
        )
    (roll,) = plan("roll", models=NO_MODELS).loops
    print(
        f"3. roll at {roll.controller_rate_hz:g} Hz: s = {roll.scale:.4f}, pi/4 = "
        f"{math.pi / 4:.4f}: the sampled cycle is {100 * (math.pi / 4 / roll.scale - 1):.1f} % "
        "larger than the describing function predicts"
    )
    plan("all", models=NO_MODELS)  # warm
    start = time.perf_counter()
    plan("all", models=NO_MODELS)
    print(f"   plan('all') (4 inner loops): {time.perf_counter() - start:.2f} s")


if __name__ == "__main__":
    main()
