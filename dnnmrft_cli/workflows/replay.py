"""Replay a logged flight on what the workspace identified: :func:`replay` (``dnnmrft replay``).

The vehicle is the workspace's identified loops on the
:data:`~dnnmrft_cli.sim.replay.BASE_VEHICLE` preset (or the vehicle given), the gains the
workspace's tunings (or the files or tunings given); the flight itself is
:func:`dnnmrft_cli.sim.replay.replay`. The result is stored as ``replay.json`` when
``write``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dnnmrft_cli.errors import MissingResultError
from dnnmrft_cli.progress import Steps
from dnnmrft_cli.sim.replay import BASE_VEHICLE, Replay
from dnnmrft_cli.sim.vehicle import Vehicle
from dnnmrft_cli.tuning.gains_file import read_tuning_file
from dnnmrft_cli.tuning.results import Tuning
from dnnmrft_cli.workflows.tune import identified_processes
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

__all__ = ["replay", "tunings_to_fly", "vehicle_to_fly"]


def vehicle_to_fly(
    vehicle: str | Path | Vehicle | None, workspace: Workspace | None
) -> tuple[Vehicle, str, list[str]]:
    """The vehicle (given, else the workspace's identified one), where it came from, notes."""
    from dnnmrft_cli.sim.identified_vehicle import vehicle_from_loops
    from dnnmrft_cli.sim.vehicle import load_vehicle, preset

    if isinstance(vehicle, Vehicle):
        return vehicle, "given", []
    if vehicle is not None:
        return load_vehicle(vehicle), f"file:{vehicle}", []
    processes, notes = ({}, []) if workspace is None else identified_processes(workspace)
    if not processes:
        where = "" if workspace is None else f" in {workspace.identification_folder}/"
        msg = (
            f"nothing to replay with: no loop is identified{where}; run "
            "'dnnmrft identify LOG' on an MRFT flight first (or give a vehicle)"
        )
        raise MissingResultError(msg)
    built, more = vehicle_from_loops(preset(BASE_VEHICLE), processes)
    return built, "identified", [*notes, *more]


def tunings_to_fly(
    tunings: Sequence[str | Path | Tuning] | None, workspace: Workspace | None
) -> dict[str, Tuning]:
    """The tunings to fly, by where each came from: those given, else the workspace's."""
    if tunings:
        return {
            f"{g.loop} gains" if isinstance(g, Tuning) else str(g): (
                g if isinstance(g, Tuning) else read_tuning_file(g)
            )
            for g in tunings
        }
    if workspace is None:
        return {}
    return {str(path): tuning for path, tuning in workspace.tunings().items()}


def replay(
    log: str | Path,
    *,
    workspace: WorkspaceLike = None,
    tunings: Sequence[str | Path | Tuning] | None = None,
    vehicle: str | Path | Vehicle | None = None,
    profile: str | None = None,
    gm: float | None = None,
    structure: str | None = None,
    wind_m_s: float | None = None,
    seed: int = 0,
    write: bool = True,
    steps: Steps | None = None,
) -> Replay:
    """Replay ``log``'s reference on the simulator and compare with the flight.

    ``tunings`` are ``dnnmrft tune`` result files or :class:`Tuning` objects whose gains are
    flown (default: the workspace's tunings); ``vehicle`` a vehicle name, file or
    :class:`Vehicle` (default: the workspace's identified loops on the ``qdrone`` preset).
    ``gm``, ``structure`` (``pd-pd``, ``pd-pid``) and ``wind_m_s`` ask for a what-if flight.
    ``write`` stores the result in the workspace (``replay.json``); with ``write=False`` and
    no ``workspace`` given, no workspace is read or written at all (give ``vehicle``).
    ``steps`` hears of the reading and of each flight's seconds flown.

    Raises :class:`~dnnmrft_cli.errors.NothingUsableError` (the log has no reference),
    :class:`MissingResultError` (nothing identified and no vehicle),
    :class:`~dnnmrft_cli.errors.SpecError` (gains of another vehicle or loop, bad options:
    ``seed`` and ``wind_m_s`` in the ranges of :data:`~dnnmrft_cli.sim.options.RANGES`,
    the simulator's, checked before anything is read).
    """
    from dnnmrft_cli.sim.options import check_range
    from dnnmrft_cli.sim.replay import replay as fly_replay

    check_range("seed", seed)  # the range simulate's seed has
    if wind_m_s is not None:
        check_range("wind_m_s", wind_m_s)
    space = None if workspace is None and not write else Workspace.of(workspace)
    if space is not None and write:
        space.check_writable()
    flown, source, notes = vehicle_to_fly(vehicle, space)
    result = fly_replay(
        log, flown, vehicle_source=source, tunings=tunings_to_fly(tunings, space),
        profile=profile, gm=gm, structure=structure, wind_m_s=wind_m_s, seed=seed,
        notes=notes, steps=steps,
    )  # fmt: skip
    if space is not None and write:
        space.write_replay(result)
    return result
