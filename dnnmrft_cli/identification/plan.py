"""What to fly: the MRFT test of each loop (``dnnmrft plan``).

Per loop the plan gives the law's parameters and the test's length:

* ``beta``: inner loops fly the inner class table's beta (-0.73, the seed's value, when
  no table is installed); a lateral loop flies the beta of the class its inner loop was
  identified as (``class_id`` of ``identification/<inner>.json``; without one, the inner
  class of lowest cost for the identified process), from the lateral class table's group
  of that inner class.
* ``h``, the relay amplitude for a target output amplitude ``a0``: the MRFT oscillates
  where the phase of the process it sees is ``-pi + arcsin(beta)`` (Eq. hb), and the
  amplitude there is ``a0 = h |G(j W0)| / s``. The describing function gives
  ``s = pi / 4`` (``h = pi a0 / (4 |G(j W0)|)``); the sampled law with its guards gives
  a larger cycle, so ``s`` is measured for the process itself: one simulation under the
  planned law at the controller rate (the MRFT of a linear process is homogeneous in
  ``h``, so this is exact for the model; the class tables' ``s_k`` is the same quantity
  for a class's process at 1 kHz). ``|G(j W0)|`` is that of the identified process in the
  workspace, else of a typical one (the built-in QDrone's linearisation); a lateral loop
  sees its process through the inner loop closed with the inner process's optimal PD.
* ``hold_s``: no switching within 20 ms of a switch (:class:`~dnnmrft_cli.mrft.law.
  MrftParameters`); ``confirm_s``: an extremum counts after this long (5 samples of the
  inner attitude loops, 10 of altitude, x and y, at the QDrone's controller rates, as the
  simulator's MRFT flights; the class table's law when one is installed), given as a time
  and as sample counts at the controller and the log rates.
* ``min_cycles``: :data:`TRANSIENT_CYCLES` of transient and the
  :data:`~dnnmrft_cli.mrft.steady.REFERENCE_CYCLES` steady cycles against which
  ``inspect`` decides which cycles are steady.

Parameter lines name the values for an MRFT-capable firmware in the style of PX4
(``param set MRFT_ROLL_BETA -0.73``) and ArduPilot (``MRFT_RLL_BETA,-0.73``). Neither
firmware ships an MRFT: these names are our suggestion, not stock parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from dnnmrft_cli.errors import (
    MissingResultError,
    ModelFileError,
    PhysicalRangeError,
    SpecError,
)
from dnnmrft_cli.identification.class_table import ClassTable, load_class_table, lowest_cost_class
from dnnmrft_cli.identification.domains import DomainName
from dnnmrft_cli.identification.identify_log import IdentificationRecord
from dnnmrft_cli.identification.model_files import MANIFEST, Models, models_folder
from dnnmrft_cli.loops import (
    LATERAL_LOOPS,
    LOOP_NAMES,
    LOOPS,
    MRFT_BETA,
    known_loops_text,
    loop_named,
)
from dnnmrft_cli.mrft.law import MrftParameters
from dnnmrft_cli.mrft.steady import REFERENCE_CYCLES
from dnnmrft_cli.plant.cascade import LateralCascade
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = [
    "AMPLITUDE_RANGE",
    "COMMAND_LIMITS",
    "CONFIRM_SAMPLES",
    "DEFAULT_TARGET",
    "DF_SCALE",
    "RATE_RANGE_HZ",
    "TRANSIENT_CYCLES",
    "LoopPlan",
    "Plan",
    "parameter_lines",
    "plan",
]

#: ``s`` of the describing function: ``a0 = 4 h |G| / pi``.
DF_SCALE = math.pi / 4.0
#: Cycles before the steady run: at most 3 in the simulated QDrone flights of
#: samples/flights (10 cycles flown per inner loop, 7-9 of them steady).
TRANSIENT_CYCLES = 3
#: Extremum confirmation samples at the controller rate (the simulator's law; ``loops.py``).
CONFIRM_SAMPLES: dict[str, int] = {loop.name: loop.confirm_samples for loop in LOOPS}
#: Default target amplitude of each loop's output: rad for attitude, m for the others.
DEFAULT_TARGET: dict[str, float] = {loop.name: loop.target_amplitude for loop in LOOPS}
#: Output unit of each loop.
OUTPUT_UNIT: dict[str, str] = {loop.name: loop.output_unit for loop in LOOPS}
#: Largest target amplitude per output unit: 20 deg (the linearisation's small angles), 1 m.
AMPLITUDE_RANGE: dict[str, float] = {"rad": math.radians(20.0), "m": 1.0}
#: The command range h must stay inside (as the simulator's MRFT flights): a normalised
#: rotor command spans 0..1, a lateral command is an acceleration [m/s^2].
COMMAND_LIMITS: dict[str, tuple[float, str]] = {
    loop.name: (loop.command_limit, loop.command_unit) for loop in LOOPS
}
#: Accepted controller and log rates [Hz].
RATE_RANGE_HZ = (10.0, 100_000.0)
#: Length of the simulation that measures a loop's cycle, in predicted periods, and its
#: most steps (a finer controller rate is simulated at a coarser step, same law in time).
_SIMULATED_PERIODS = 16
_MAX_SIMULATED_STEPS = 100_000
#: Log samples per cycle below which a cycle is poorly resolved.
_MIN_SAMPLES_PER_CYCLE = 20


@dataclass(frozen=True)
class LoopPlan(Result):
    """The MRFT test of one loop (module docstring).

    ``h`` is in ``h_unit``, ``target_amplitude`` in ``unit``. ``gain`` is ``|G(j W0)|``
    of the process the law sees (``process_source``: ``identified`` or ``typical``),
    ``scale`` the ``s`` used (``scale_source``), ``period_s`` the predicted cycle.
    ``confirm_samples`` counts the confirmation at ``controller_rate_hz``,
    ``confirm_log_samples`` at ``log_rate_hz``. ``min_test_s`` is ``min_cycles``
    predicted periods.
    """

    loop: str
    beta: float
    h: float
    hold_s: float
    confirm_s: float
    min_cycles: int
    h_unit: str
    target_amplitude: float
    unit: str
    period_s: float
    min_test_s: float
    gain: float
    scale: float
    confirm_samples: int
    controller_rate_hz: float
    confirm_log_samples: float
    log_rate_hz: float
    process_source: str
    process: InnerProcess | LateralProcess
    beta_source: str
    scale_source: str
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Plan(Result):
    """What to fly (``dnnmrft.plan/1``): one :class:`LoopPlan` per loop, and notes."""

    SCHEMA = "dnnmrft.plan/1"

    loops: tuple[LoopPlan, ...]
    notes: tuple[str, ...] = ()


def parameter_lines(loop: LoopPlan, style: str) -> list[str]:
    """The loop's law as parameter lines of ``style`` ``px4`` or ``ardupilot``.

    Suggested names for an MRFT-capable firmware (module docstring), not stock ones:
    ``BETA``, ``H`` (command units), ``HOLD`` (s) and ``CONF`` (samples at the
    controller rate).
    """
    values = (
        ("BETA", f"{loop.beta:.4g}"),
        ("H", f"{loop.h:.4g}"),
        ("HOLD", f"{loop.hold_s:g}"),
        ("CONF", str(loop.confirm_samples)),
    )
    if style == "px4":
        return [f"param set MRFT_{loop_named(loop.loop).px4_axis}_{k} {v}" for k, v in values]
    if style == "ardupilot":
        return [f"MRFT_{loop_named(loop.loop).ardupilot_axis}_{k},{v}" for k, v in values]
    msg = f"unknown parameter style '{style}'; expected px4 or ardupilot"
    raise SpecError(msg)


# -- inputs ---------------------------------------------------------------------------------
def _loops(loops: str | Sequence[str]) -> tuple[list[str], bool]:
    """The canonical loop names asked for, in table order; whether ``all`` was asked."""
    names = [loops] if isinstance(loops, str) else list(loops)
    if any(n.strip().lower() == "all" for n in names):
        return list(LOOP_NAMES), True
    chosen = set()
    for name in names:
        chosen.add(loop_named(name, also=("all",)).name)
    if not chosen:
        msg = f"no loop to plan; expected all or one of {known_loops_text()}"
        raise SpecError(msg)
    return [n for n in LOOP_NAMES if n in chosen], False


def _rate(value: float | None, what: str) -> float | None:
    if value is None:
        return None
    lo, hi = RATE_RANGE_HZ
    if not (math.isfinite(value) and lo <= value <= hi):
        msg = f"the {what} must lie in [{lo:g}, {hi:g}] Hz, got {value:g}"
        raise SpecError(msg)
    return float(value)


def _target(loop: str, target: float | Mapping[str, float] | None) -> float:
    value = target.get(loop) if isinstance(target, Mapping) else target
    if value is None:
        return DEFAULT_TARGET[loop]
    unit = OUTPUT_UNIT[loop]
    top = AMPLITUDE_RANGE[unit]
    if not (math.isfinite(value) and 0.0 < value <= top):
        msg = (
            f"the target amplitude of the {loop} loop must lie in (0, {top:.3g}] {unit}, "
            f"got {value:g}"
        )
        raise SpecError(msg)
    return float(value)


# -- class tables ----------------------------------------------------------------------------
class _Tables:
    """The installed class tables, read once (their files checked against the manifest).

    A folder without a manifest has no models: the inner beta is then the seed's; a
    manifest whose files are missing or tampered with is a :class:`ModelFileError`.
    """

    def __init__(self, folder: Path | None) -> None:
        self._folder = folder
        self._models: Models | None = None
        self._loaded = False
        self._tables: dict[str, ClassTable | None] = {}

    def _load(self) -> Models | None:
        if not self._loaded:
            folder = models_folder() if self._folder is None else self._folder
            self._models = Models.load(folder) if (folder / MANIFEST).exists() else None
            self._loaded = True
        return self._models

    def table(self, domain: DomainName) -> ClassTable | None:
        """The ``domain`` table; None when no models, or none of this domain, are installed."""
        if domain not in self._tables:
            models = self._load()
            name = f"{domain}_classes.json"
            table = None
            if models is not None and name in models.files:
                table = load_class_table(models.path(name), domain)
            self._tables[domain] = table
        return self._tables[domain]

    def where(self, domain: str) -> str:
        """The table's path, for messages."""
        folder = self._folder if self._folder is not None else models_folder()
        return str(folder / f"{domain}_classes.json")


# -- one loop ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Context:
    identified: Mapping[str, IdentificationRecord]
    where: Mapping[str, str]
    typical: Mapping[str, InnerProcess | LateralProcess]
    default_rates: Mapping[str, float]
    tables: _Tables
    controller_rate_hz: float | None
    log_rate_hz: float | None


def _typical(ctx: _Context, loop: str) -> InnerProcess | LateralProcess:
    try:
        return ctx.typical[loop]
    except KeyError:
        msg = f"no typical {loop} process to plan with (none identified, none given)"
        raise MissingResultError(msg) from None


def _default_rate(ctx: _Context, loop: str) -> float:
    try:
        return float(ctx.default_rates[loop])
    except KeyError:
        msg = f"no controller rate for the {loop} loop (give the controller rate)"
        raise SpecError(msg) from None


def _inner_beta(ctx: _Context) -> tuple[float, str, ClassTable | None]:
    table = ctx.tables.table("inner")
    if table is None or table.beta is None:
        return MRFT_BETA, "the seed's -0.73 (no inner class table installed)", None
    return table.beta, "the inner class table", table


def _lowest_cost_class(ctx: _Context, process: InnerProcess) -> int | None:
    """The inner class whose controller costs ``process`` least (as ``identify`` picks it)."""
    table = ctx.tables.table("inner")
    if table is None or table.beta is None:
        return None
    return lowest_cost_class(process, table.groups[0])


def _lateral_beta(ctx: _Context, loop: str, inner: str) -> tuple[float, str, InnerProcess]:
    """Beta of lateral ``loop`` from its inner loop's class (and where from); the inner process."""
    record = ctx.identified.get(inner)
    if record is None:
        where = ctx.where.get("", "the workspace")
        msg = (
            f"the {loop} beta depends on the class of the {inner} loop, and {where} holds "
            f"no identification of the {inner} loop: identify it first"
        )
        raise MissingResultError(msg)
    path = ctx.where.get(inner, f"the {inner} identification")
    class_id = record.class_id
    inner_process = record.process
    if not isinstance(inner_process, InnerProcess):  # the record checks it; for mypy
        msg = f"{path}: the {inner} process is not a SOIPTD process"
        raise SpecError(msg)
    chosen = f"{inner} class {class_id}"
    if class_id is None:
        class_id = _lowest_cost_class(ctx, inner_process)
        if class_id is None:
            msg = (
                f"the {loop} beta depends on the class of the {inner} loop, and {path} names "
                "none (no class_id) and no inner class table is installed to find it: "
                "identify the inner loop from an MRFT log first"
            )
            raise MissingResultError(msg)
        chosen = f"{inner} class {class_id}, the lowest joint cost for its process"
    table = ctx.tables.table("lateral")
    if table is None:
        msg = (
            f"the lateral class table {ctx.tables.where('lateral')} is not installed: the "
            f"{loop} beta comes from it"
        )
        raise ModelFileError(msg)
    for group in table.groups:
        if group.inner_class == class_id:
            return group.beta, f"lateral class table, {chosen}", inner_process
    msg = (
        f"{ctx.tables.where('lateral')} has no group for inner class {class_id} (the {inner} "
        "loop's class)"
    )
    raise ModelFileError(msg)


@dataclass(frozen=True)
class _Seen:
    """What the law of one loop sees: the process (and the inner loop), beta, law table."""

    process: InnerProcess | LateralProcess
    source: str
    model: InnerProcess | LateralProcess | LateralCascade  # a cascade: through the inner loop
    beta: float
    beta_source: str
    law_table: ClassTable | None


def _seen(ctx: _Context, loop: str) -> _Seen:
    from dnnmrft_cli.tuning.results import tune

    inner = LATERAL_LOOPS.get(loop)
    record = ctx.identified.get(loop)
    process = _typical(ctx, loop) if record is None else record.process
    source = "typical" if record is None else "identified"
    if inner is None:
        beta, beta_source, table = _inner_beta(ctx)
        return _Seen(process, source, process, beta, beta_source, table)
    beta, beta_source, inner_process = _lateral_beta(ctx, loop, inner)
    assert isinstance(process, LateralProcess)  # noqa: S101 (built as one)
    cascade = LateralCascade(inner_process, tune(inner, inner_process).gains, process)
    return _Seen(process, source, cascade, beta, beta_source, ctx.tables.table("lateral"))


def _simulated_cycle(
    seen: _Seen, h: float, confirm_s: float, rate: float, period: float
) -> tuple[float, float]:
    """``(amplitude, period)`` of the model's cycle under the planned law (nan: none)."""
    from dnnmrft_cli.mrft.simulator import simulate_mrft

    duration = _SIMULATED_PERIODS * period
    dt = max(1.0 / rate, duration / _MAX_SIMULATED_STEPS)
    params = MrftParameters(
        beta=seen.beta, h=h, confirm_samples=max(1, math.ceil(confirm_s / dt - 1e-9))
    )
    cycle = simulate_mrft(seen.model, params, dt=dt, duration=duration).limit_cycle()
    return float(cycle.amplitude), float(cycle.period_s)


def _plan_loop(ctx: _Context, loop: str, target: float) -> LoopPlan:
    from dnnmrft_cli.mrft.describing_function import predict_limit_cycle

    seen = _seen(ctx, loop)
    predicted = predict_limit_cycle(seen.model, seen.beta, 1.0)
    gain = float(predicted.amplitude) * math.pi / 4.0  # a0 = 4 h |G| / pi at h = 1
    if not (math.isfinite(gain) and gain > 0):
        msg = f"the {loop} process never reaches the MRFT test phase of beta {seen.beta:g}"
        raise SpecError(msg)
    default_rate = _default_rate(ctx, loop)
    law = None if seen.law_table is None else seen.law_table.law
    confirm_s = (
        CONFIRM_SAMPLES[loop] / default_rate if law is None else law.confirm_samples / law.rate_hz
    )
    rate = ctx.controller_rate_hz or default_rate
    log_rate = ctx.log_rate_hz or rate
    h_df = DF_SCALE * target / gain
    amplitude, period = _simulated_cycle(seen, h_df, confirm_s, rate, float(predicted.period_s))
    notes: list[str] = []
    if math.isfinite(amplitude) and amplitude > 0 and math.isfinite(period):
        scale, scale_source = DF_SCALE * target / amplitude, f"simulated at {rate:g} Hz"
    else:  # no cycle in the simulation: the describing function alone
        scale, scale_source, period = DF_SCALE, "describing function", float(predicted.period_s)
        notes.append(f"{loop}: no limit cycle in the simulation; h from the describing function")
    h = scale * target / gain
    params = _law(loop, seen.beta, h, confirm_s, rate)
    min_cycles = TRANSIENT_CYCLES + REFERENCE_CYCLES
    warnings = notes + _warnings(loop, h, params.hold_time_s, confirm_s, period, log_rate)
    warnings += _retest(loop, ctx.identified.get(loop))
    return LoopPlan(
        loop=loop, beta=seen.beta, h=h, hold_s=params.hold_time_s, confirm_s=confirm_s,
        min_cycles=min_cycles, h_unit=COMMAND_LIMITS[loop][1], target_amplitude=target,
        unit=OUTPUT_UNIT[loop], period_s=period, min_test_s=min_cycles * period, gain=gain,
        scale=scale, confirm_samples=params.confirm_samples, controller_rate_hz=rate,
        confirm_log_samples=confirm_s * log_rate, log_rate_hz=log_rate,
        process_source=seen.source, process=seen.process, beta_source=seen.beta_source,
        scale_source=scale_source, warnings=tuple(warnings),
    )  # fmt: skip


#: A 95 % lower bound below this fraction of the gain margin's value asks for a re-test.
LOOSE_BOUND = 0.8


def _retest(loop: str, record: IdentificationRecord | None) -> list[str]:
    """What would tighten the last test's bounds, where they are loose.

    The set's width scales as ``sigma / sqrt(n)`` (the residual's noise over the
    independent samples the fit counted): a test ``k`` times longer, or a log ``k`` times
    faster, narrows it by about ``sqrt(k)``; less noise narrows it in proportion.
    """
    identified = None if record is None else record.identified
    if identified is None or identified.tuning.bounds is None:
        return []
    gm = identified.tuning.bounds.gain_margin
    if not (math.isfinite(gm.value) and gm.value > 0) or gm.lower_95 >= LOOSE_BOUND * gm.value:
        return []
    ratio = gm.lower_95 / gm.value
    need = (1.0 - LOOSE_BOUND) / max(1.0 - ratio, 1e-9)  # the width to keep, as a fraction
    longer = max(2, math.ceil(1.0 / need**2))
    samples = (
        ""
        if identified.uncertainty is None
        else (f" ({identified.uncertainty.n_independent:.0f} independent samples)")
    )
    return [
        (
            f"{loop}: the last test bounds the gain margin at {gm.lower_95:.3g} for a value of "
            f"{gm.value:.3g} (95 %){samples}: a test about {longer}x longer, a log {longer}x "
            f"faster, or {math.sqrt(longer):.2g}x less noise would bring the bound within "
            f"{100 * (1 - LOOSE_BOUND):.0f} % of the value"
        )
    ]


def _law(loop: str, beta: float, h: float, confirm_s: float, rate: float) -> MrftParameters:
    samples = max(1, math.ceil(confirm_s * rate - 1e-9))
    try:
        return MrftParameters(beta=beta, h=h, confirm_samples=samples)
    except PhysicalRangeError as err:
        msg = f"no MRFT law for the {loop} loop: {err}"
        raise SpecError(msg) from err


def _warnings(
    loop: str, h: float, hold_s: float, confirm_s: float, period: float, log_rate: float
) -> list[str]:
    out: list[str] = []
    limit, unit = COMMAND_LIMITS[loop]
    if h >= limit:
        out.append(
            f"{loop}: h = {h:.3g} {unit} is beyond the command range (below {limit:g}); "
            "aim at a smaller amplitude"
        )
    if hold_s >= period / 2:
        out.append(
            f"{loop}: the hold time {hold_s:g} s is not below half the predicted period "
            f"{period:.3g} s; the relay would switch late"
        )
    if confirm_s * log_rate < 1:
        out.append(
            f"{loop}: a log at {log_rate:g} Hz cannot resolve the {confirm_s * 1e3:.3g} ms "
            "confirmation"
        )
    if period * log_rate < _MIN_SAMPLES_PER_CYCLE:
        out.append(
            f"{loop}: a log at {log_rate:g} Hz samples the predicted {period:.3g} s cycle "
            f"fewer than {_MIN_SAMPLES_PER_CYCLE} times"
        )
    return out


def plan(
    loops: str | Sequence[str] = "all",
    *,
    typical: Mapping[str, InnerProcess | LateralProcess],
    default_rates: Mapping[str, float],
    identified: Mapping[str, IdentificationRecord] | None = None,
    where: Mapping[str, str] | None = None,
    target_amplitude: float | Mapping[str, float] | None = None,
    log_rate_hz: float | None = None,
    controller_rate_hz: float | None = None,
    models: Path | None = None,
) -> Plan:
    """The MRFT test of each of ``loops`` (``"all"`` or loop names; module docstring).

    ``identified`` are the loops identified so far (their processes and classes), by
    loop; ``where`` names where each came from (by loop; ``""``: the folder of them all)
    for messages. ``typical`` is the process of each loop to plan with where none is
    identified, ``default_rates`` each loop's controller rate [Hz] (the workflow layer
    gives the built-in QDrone's). ``target_amplitude`` is the output amplitude to aim at
    (one value for every loop, in each loop's output unit, or per loop; default
    :data:`DEFAULT_TARGET`). ``controller_rate_hz`` (default: ``default_rates``) turns
    the confirmation time into samples for the firmware, ``log_rate_hz`` (default: the
    controller rate) into samples of the log. ``models`` is the folder of the class
    tables (default: the installed models,
    :func:`~dnnmrft_cli.identification.model_files.models_folder`).

    A lateral loop needs its inner loop's class: asked for by name, its absence is a
    :class:`MissingResultError` (a missing table a :class:`ModelFileError`); under
    ``"all"`` the loop is left out with a note saying why.
    """
    names, every = _loops(loops)
    ctx = _Context(
        identified=dict(identified or {}),
        where=dict(where or {}),
        typical=typical,
        default_rates=default_rates,
        tables=_Tables(None if models is None else Path(models)),
        controller_rate_hz=_rate(controller_rate_hz, "controller rate"),
        log_rate_hz=_rate(log_rate_hz, "log rate"),
    )
    targets = {name: _target(name, target_amplitude) for name in names}
    planned: list[LoopPlan] = []
    notes: list[str] = []
    for name in names:
        try:
            planned.append(_plan_loop(ctx, name, targets[name]))
        except (MissingResultError, ModelFileError) as err:
            if not every or name not in LATERAL_LOOPS:
                raise
            notes.append(f"{name} left out: {err}")
    return Plan(tuple(planned), tuple(notes))
