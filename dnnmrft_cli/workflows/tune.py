"""Tuning with the workspace: :func:`tune`, :func:`tune_workspace` and :func:`margins`.

These are the library calls behind ``dnnmrft tune`` and ``dnnmrft margins``. A process
not given is the workspace's identified one; a lateral loop's trade-off curve comes with
its predicted tracking (the figure-eight flown once per minimum gain margin), so the
library call and the command give the same result. Tunings are stored only when
``write`` (the command's default; ``--no-save`` leaves the workspace as it was).

Each loop flies on the controller :func:`~dnnmrft_cli.workflows.controllers.choose_controllers`
picks (the caller's rate, else the identification's, else continuous); with an
identification's model set the gains hold the request over it at ``confidence``
(``nominal``: on the point model alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, TypeVar

from dnnmrft_cli.errors import MissingResultError, SpecError
from dnnmrft_cli.loops import LATERAL_LOOPS, loop_named
from dnnmrft_cli.plant.controller import PidGains
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.progress import Steps, counted
from dnnmrft_cli.tuning import results as tuning
from dnnmrft_cli.tuning.results import Margins, Tuning, WorkspaceTuning
from dnnmrft_cli.workflows.controllers import (
    ChosenControllers,
    RateSpec,
    choose_controllers,
    parse_derivative,
)
from dnnmrft_cli.workspace import Workspace, WorkspaceLike

if TYPE_CHECKING:
    from dnnmrft_cli.identification.identify import LoopIdentification
    from dnnmrft_cli.plant.digital import DigitalController
    from dnnmrft_cli.plant.model_set import ModelSet

__all__ = ["identified_processes", "loop_processes", "margins", "tune", "tune_workspace"]

_Proc = TypeVar("_Proc", InnerProcess, LateralProcess)
_STRUCTURES = ("pd", "pd-pd", "pd-pid")


def _identified(space: Workspace, loop: str, kind: type[_Proc], option: str) -> _Proc:
    try:
        record = space.identification(loop)
    except MissingResultError as err:
        msg = f"{err} (pass the {loop} process with {option})"
        raise MissingResultError(msg) from err
    if not isinstance(record.process, kind):  # the record checks it; a guard for mypy
        msg = f"{space.identification_path(loop)}: the {loop} process is not usable"
        raise SpecError(msg)
    return record.process


def loop_processes(
    loop: str,
    process: InnerProcess | LateralProcess | None,
    inner: InnerProcess | None,
    workspace: WorkspaceLike,
    options: tuple[str, str] = ("--process", "--inner"),
) -> tuple[InnerProcess | LateralProcess, InnerProcess | None]:
    """``loop``'s process and (x/y) its inner process: those given, else the workspace's.

    ``options`` name where the processes are given (the command's options, the library's
    keywords ``process=``/``inner=``), for the message when the workspace has none.
    """
    inner_name = LATERAL_LOOPS.get(loop)
    if inner_name is None:
        if inner is not None:
            msg = f"an inner process applies to the lateral loops x and y, not to {loop}"
            raise SpecError(msg)
        if process is None:
            process = _identified(Workspace.of(workspace), loop, InnerProcess, options[0])
        return process, None
    if process is None:
        process = _identified(Workspace.of(workspace), loop, LateralProcess, options[0])
    if inner is None:
        inner = _identified(Workspace.of(workspace), inner_name, InnerProcess, options[1])
    return process, inner


def tune(
    loop: str,
    process: InnerProcess | LateralProcess | None = None,
    *,
    inner: InnerProcess | None = None,
    structure: str | None = None,
    gm: float | None = None,
    pm: float | None = None,
    tradeoff: Sequence[float] | None = None,
    controller_rate: RateSpec = None,
    derivative: str | None = None,
    confidence: float = 0.99,
    nominal: bool = False,
    workspace: WorkspaceLike = None,
    write: bool = False,
    steps: Steps | None = None,
) -> Tuning:
    """Optimal (ISE) gains of ``loop`` with their margins.

    :func:`dnnmrft_cli.tuning.results.tune` on ``process`` (and ``inner`` for x/y), or
    on the processes identified in ``workspace`` where they are not given. A lateral
    loop's ``tradeoff`` curve carries its predicted tracking
    (:func:`dnnmrft_cli.sim.tradeoff.predict_tracking`). ``write`` stores the tuning in
    the workspace (``tuning/<loop>.json``). ``controller_rate`` (Hz: one for every loop,
    per loop, or ``"roll=500,y=250"``) and ``derivative`` (``measured``/``difference``)
    say how the gains fly, where the identification's defaults do not apply; the model
    sets of a workspace identification (of the processes not given) make the gains hold
    their request at ``confidence`` unless ``nominal``.

    >>> import dnnmrft_cli as d
    >>> t = d.tune("roll", d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009))
    >>> round(t.margins.phase_margin_deg, 1), t.structure
    (20.0, 'pd')
    """
    name = loop_named(loop).name
    space = Workspace.of(workspace) if write or process is None else None
    if space is not None and write:
        space.check_writable()
    plant, inner_plant = loop_processes(name, process, inner, space)
    known = _Identified(space, given=(process, inner), loop=name)
    chosen = choose_controllers(
        name, controller_rate, parse_derivative(derivative), known.of, known.profile(name)
    )
    result = tuning.tune(
        name, plant, inner=inner_plant, structure=structure, gm=gm, pm=pm, tradeoff=tradeoff,
        controller=chosen.controller, inner_controller=chosen.inner_controller,
        uncertainty=known.uncertainty(name), inner_uncertainty=known.inner_uncertainty(name),
        confidence=confidence, nominal=nominal,
    )  # fmt: skip
    result = _noted(result, chosen)
    if result.tradeoff is not None and result.inner is not None:
        from dnnmrft_cli.sim.tradeoff import predict_tracking

        result = predict_tracking(result, steps=steps)
    if space is not None and write:
        space.write_tuning(result)
    return result


class _Identified:
    """What the workspace's identifications say of each loop's controller and models.

    Only the identifications of processes taken from the workspace count: a process the
    caller gave has no test behind it (no recorded controller, no model set).
    """

    def __init__(
        self,
        space: Workspace | None,
        given: tuple[object, object] = (None, None),
        loop: str = "",
    ) -> None:
        self._space = space
        self._given = given
        self._loop = loop

    def _record(self, loop: str) -> LoopIdentification | None:
        own = loop == self._loop
        if self._space is None or self._given[0 if own else 1] is not None:
            return None
        found = self._space.find_identification(loop)
        return None if found is None else found.identified

    def of(self, loop: str) -> tuple[DigitalController, str] | None:
        """The controller recorded with ``loop``'s identification, and its source."""
        record = self._record(loop)
        if record is None:
            return None
        if record.tuning.controller.sampled:  # the controller its test flew on
            return record.tuning.controller, "the controller its test flew on"
        if record.test_rate_hz is None:
            return None
        from dnnmrft_cli.plant.digital import DigitalController

        return DigitalController(record.test_rate_hz), "the rate its test flew at"

    def profile(self, loop: str) -> str | None:
        """The profile ``loop``'s log was read with (``None``: none known)."""
        if self._space is None:
            return None
        found = self._space.find_identification(loop)
        return None if found is None else found.profile

    def uncertainty(self, loop: str) -> ModelSet | None:
        """The model set of ``loop``'s identification."""
        record = self._record(loop)
        return None if record is None else record.uncertainty

    def inner_uncertainty(self, loop: str) -> ModelSet | None:
        """The model set of the inner loop's identification (x/y), else ``None``."""
        inner = LATERAL_LOOPS.get(loop)
        return None if inner is None else self.uncertainty(inner)


def _noted(result: Tuning, chosen: ChosenControllers) -> Tuning:
    """``result`` with the notes saying which controllers it was computed for."""
    return replace(result, notes=(*chosen.notes, *result.notes))


def identified_processes(
    workspace: WorkspaceLike,
) -> tuple[dict[str, InnerProcess | LateralProcess], list[str]]:
    """Every loop's identified process in ``workspace`` (inner loops first), and notes."""
    records, notes = Workspace.of(workspace).identifications()
    return {loop: record.process for loop, record in records.items()}, notes


def tune_workspace(
    workspace: WorkspaceLike = None,
    *,
    structure: str | None = None,
    gm: float | None = None,
    pm: float | None = None,
    controller_rate: RateSpec = None,
    derivative: str | None = None,
    confidence: float = 0.99,
    nominal: bool = False,
    write: bool = False,
    steps: Steps | None = None,
) -> WorkspaceTuning:
    """:func:`tune` for every loop identified in ``workspace``, inner loops first.

    Each inner loop is tuned alone and each lateral loop as a cascade on its identified
    inner process, exactly as :func:`tune` does for that one loop: ``gm``/``pm`` constrain
    each inner loop tuned alone and the outer loop of each cascade. ``structure`` is that
    of the lateral cascades (``pd-pd`` or ``pd-pid``; ``pd`` is the inner loops' only
    structure). ``controller_rate``, ``derivative``, ``confidence`` and ``nominal`` are
    :func:`tune`'s. ``write`` stores every tuning once all succeeded.
    :class:`MissingResultError` when nothing is identified, or when a lateral loop's inner
    loop is not. ``steps`` hears of each loop tuned.
    """
    space = Workspace.of(workspace)
    if structure is not None and structure not in _STRUCTURES:
        msg = f"the structure must be pd (inner loops), pd-pd or pd-pid (x, y), not '{structure}'"
        raise SpecError(msg)
    if write:
        space.check_writable()
    processes, notes = identified_processes(space)
    if not processes:
        msg = (
            f"nothing to tune: no loop is identified in {space.identification_folder}/"
            " (no <loop>.json there)"
        )
        raise MissingResultError(msg)
    lateral_structure = None if structure == "pd" else structure
    form = parse_derivative(derivative)
    known = _Identified(space)
    tunings: list[Tuning] = []
    for loop in counted(steps, "tuning", list(processes)):
        inner_name = LATERAL_LOOPS.get(loop)
        chosen = choose_controllers(loop, controller_rate, form, known.of, known.profile(loop))
        inner = None
        if inner_name is not None:
            found = processes.get(inner_name)
            if not isinstance(found, InnerProcess):
                msg = (
                    f"the {loop} loop acts through the {inner_name} loop: no identification"
                    f" of the {inner_name} loop in {space.root}/"
                )
                raise MissingResultError(msg)
            inner = found
        tuned = tuning.tune(
            loop, processes[loop], inner=inner,
            structure=None if inner is None else lateral_structure, gm=gm, pm=pm,
            controller=chosen.controller, inner_controller=chosen.inner_controller,
            uncertainty=known.uncertainty(loop), inner_uncertainty=known.inner_uncertainty(loop),
            confidence=confidence, nominal=nominal,
        )  # fmt: skip
        tunings.append(_noted(tuned, chosen))
    result = WorkspaceTuning(str(space.root), tuple(tunings), tuple(notes))
    if write:
        for each in result.loops:
            space.write_tuning(each)
    return result


def margins(
    loop: str,
    process: InnerProcess | LateralProcess | None,
    gains: PidGains,
    *,
    inner: InnerProcess | None = None,
    inner_gains: PidGains | None = None,
    warn_gm: float = 1.2,
    warn_pm: float = 6.0,
    controller_rate: RateSpec = None,
    derivative: str | None = None,
    workspace: WorkspaceLike = None,
) -> Margins:
    """:func:`dnnmrft_cli.tuning.results.margins`, the processes not given the workspace's.

    The gains fly on the controller :func:`tune` would pick (``controller_rate``,
    ``derivative``, else the identification's, else continuous).
    """
    name = loop_named(loop).name
    if LATERAL_LOOPS.get(name) is None and inner_gains is not None:
        msg = f"inner gains apply to the lateral loops x and y, not to {name}"
        raise SpecError(msg)
    plant, inner_plant = loop_processes(name, process, inner, workspace)
    space = (
        None
        if process is not None and (inner is not None or inner_plant is None)
        else (Workspace.of(workspace))
    )
    known = _Identified(space, given=(process, inner), loop=name)
    chosen = choose_controllers(
        name, controller_rate, parse_derivative(derivative), known.of, known.profile(name)
    )
    result = tuning.margins(
        name, plant, gains, inner=inner_plant, inner_gains=inner_gains,
        warn_gm=warn_gm, warn_pm=warn_pm, controller=chosen.controller,
        inner_controller=chosen.inner_controller,
    )  # fmt: skip
    return replace(result, notes=(*chosen.notes, *result.notes))
