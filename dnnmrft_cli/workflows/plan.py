"""What to fly, from what the workspace identified: :func:`plan` (``dnnmrft plan``).

The stage (:func:`dnnmrft_cli.identification.plan.plan`) is handed the workspace's
identified loops and, for the loops not identified, the built-in QDrone's hover
linearisation and controller rates (:data:`TYPICAL_VEHICLE`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.identification.plan import Plan
from dnnmrft_cli.loops import LOOPS
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

__all__ = ["TYPICAL_VEHICLE", "plan", "typical_loops"]

#: The vehicle whose loops are planned with where none is identified.
TYPICAL_VEHICLE = "qdrone"


def typical_loops() -> tuple[dict[str, InnerProcess | LateralProcess], dict[str, float]]:
    """The typical vehicle's process and controller rate [Hz] of every loop."""
    from dnnmrft_cli.sim.vehicle import PRESETS

    vehicle = PRESETS[TYPICAL_VEHICLE]
    lin = vehicle.linear_parameters()
    processes = {loop.name: lin.loop(loop.name) for loop in LOOPS}
    rates = {
        loop.name: float(vehicle.inner_hz if loop.at_inner_rate else vehicle.outer_hz)
        for loop in LOOPS
    }
    return processes, rates


def plan(
    loops: str | Sequence[str] = "all",
    workspace: WorkspaceLike = None,
    *,
    target_amplitude: float | Mapping[str, float] | None = None,
    log_rate_hz: float | None = None,
    controller_rate_hz: float | None = None,
    models: str | Path | None = None,
) -> Plan:
    """The MRFT test of each of ``loops`` (``"all"`` or loop names).

    ``workspace`` (a :class:`~dnnmrft_cli.workspace.Workspace` or a folder; default: the
    usual one) supplies identified processes and classes; the rest is
    :func:`dnnmrft_cli.identification.plan.plan`'s.
    """
    from dnnmrft_cli.identification.plan import plan as plan_tests

    space = Workspace.of(workspace)
    records, _ = space.identifications()
    identified: dict[str, IdentificationRecord] = dict(records)
    where = {loop: str(space.identification_path(loop)) for loop in identified}
    where[""] = f"{space.root}/"
    typical, rates = typical_loops()
    return plan_tests(
        loops, typical=typical, default_rates=rates, identified=identified, where=where,
        target_amplitude=target_amplitude, log_rate_hz=log_rate_hz,
        controller_rate_hz=controller_rate_hz, models=None if models is None else Path(models),
    )  # fmt: skip
