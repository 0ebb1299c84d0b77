"""Linear process models of a multirotor's control loops (seed section II).

Two classes of process are used, both with a pure time delay at the input:

* :class:`InnerProcess`, the second order plus integrator with time delay (SOIPTD) model
  of the attitude and altitude loops (seed Eq. innerloopdyn)::

      G_in(s) = K exp(-tau s) / (s (T_prop s + 1)(T1 s + 1))

* :class:`LateralProcess`, the lateral motion from tilt to position (seed Eq. sidemotion)::

      G_out(s) = K exp(-tau s) / (s (T2 s + 1))

Every field is either a float or a 1-D numpy array; arrays describe a batch of processes
of one class (the dataset generator simulates thousands at once). Units: time constants
and delays in seconds; ``K`` in output units per (command unit * second).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Self

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import ProcessError, SpecError
from dnnmrft_cli.loops import find_loop
from dnnmrft_cli.serialise import Result

if TYPE_CHECKING:
    from dnnmrft_cli.serialise import _At

__all__ = [
    "InnerProcess",
    "LateralProcess",
    "Process",
    "check_process_of",
    "parse_assignments",
    "process_class",
]

FloatOrArray = float | NDArray[np.float64]


def parse_assignments(text: str, what: str) -> dict[str, float]:
    """Parse ``"a=1,b=2.5"`` into ``{"a": 1.0, "b": 2.5}``.

    Raises :class:`SpecError` with a message naming ``what`` on any malformed part.
    """
    result: dict[str, float] = {}
    if not text.strip():
        msg = f"{what} is empty; expected e.g. 'K=68,T_prop=0.064,T1=0.25,tau=0.001'"
        raise SpecError(msg)
    for part in text.split(","):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or not name:
            msg = f"{what}: '{part.strip()}' is not of the form name=value"
            raise SpecError(msg)
        if name in result:
            msg = f"{what}: '{name}' is given twice"
            raise SpecError(msg)
        try:
            number = float(value)
        except ValueError:
            msg = f"{what}: value of '{name}' is not a number: '{value.strip()}'"
            raise SpecError(msg) from None
        if not math.isfinite(number):
            msg = f"{what}: value of '{name}' is not finite: '{value.strip()}'"
            raise SpecError(msg)
        result[name] = number
    return result


@dataclass(frozen=True)
class _DelayedProcess(Result):
    """Common behaviour of the delayed integrating process classes."""

    #: The model class's name, written as ``kind`` (it picks the class on reading).
    KIND: ClassVar[str] = ""
    #: Names of the time constants (seconds), in the order of the denominator factors.
    LAGS: ClassVar[tuple[str, ...]] = ()
    #: The seed's domain of each time parameter (seconds), step 1 of "Identification Steps".
    DOMAIN: ClassVar[dict[str, tuple[float, float]]] = {}
    #: Poles at the origin.
    integrators: ClassVar[int] = 1
    #: The loops it models (for messages).
    ROLE: ClassVar[str] = ""

    #: Physical range of each parameter (closed interval): values outside are not a
    #: multirotor loop (or would overflow the numerics) and are refused before any work.
    #: ``K`` in output units per command unit per second; times in seconds.
    PHYSICAL: ClassVar[dict[str, tuple[float, float]]] = {
        "K": (1e-6, 1e6),
        "T_prop": (1e-4, 100.0),
        "T1": (1e-4, 100.0),
        "T2": (1e-4, 100.0),
        "tau": (0.0, 1.0),
    }

    def __post_init__(self) -> None:
        for f in fields(self):
            given = getattr(self, f.name)
            try:
                raw = np.asarray(given)
            except ValueError:  # ragged lists
                raw = np.asarray(None)
            if raw.dtype.kind not in "iuf":  # a bool, a string, None: no number
                msg = f"{_describe(f.name)} must be a number, not {_short_repr(given)}"
                raise ProcessError(msg, f.name)
            value = raw.astype(float, copy=False)
            if value.ndim > 1:
                msg = f"{_describe(f.name)} must be a number or a 1-D array"
                raise ProcessError(msg, f.name)
            if not np.all(np.isfinite(value)):
                bad = _first(value, ~np.isfinite(value))
                msg = f"{_describe(f.name)} must be finite, got {bad}"
                raise ProcessError(msg, f.name)
            lo, hi = self.PHYSICAL[f.name]
            if np.any(value < lo) or np.any(value > hi):
                msg = (
                    f"{_describe(f.name)} must lie in [{lo:g}, {hi:g}]{_unit(f.name)}, "
                    f"got {_worst(value, lo, hi)}"
                )
                raise ProcessError(msg, f.name)
            object.__setattr__(self, f.name, value if value.ndim == 1 else float(value))
        sizes = {np.size(getattr(self, f.name)) for f in fields(self)} - {1}
        if len(sizes) > 1:
            msg = "batched parameters must all have the same length"
            raise ProcessError(msg)

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_spec(cls, text: str, what: str = "process") -> Self:
        """Build from ``"K=68,T_prop=0.064,T1=0.2494,tau=0.0009"`` (any order)."""
        values = parse_assignments(text, what)
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(values) - set(names))
        missing = [n for n in names if n not in values]
        if unknown:
            msg = f"{what}: unknown parameter(s) {', '.join(unknown)}; expected {', '.join(names)}"
            raise SpecError(msg)
        if missing:
            msg = f"{what}: missing parameter(s) {', '.join(missing)}; expected {', '.join(names)}"
            raise SpecError(msg)
        return cls(**values)

    @classmethod
    def from_dict(cls, obj: object, where: str = "") -> Self:
        """Inverse of :meth:`to_dict` (the generic reader of :mod:`dnnmrft_cli.serialise`).

        The ``kind`` key is not required here (it picks the class where either may
        come); every parameter is. :class:`~dnnmrft_cli.errors.ResultFormatError`
        (also a :class:`SpecError`) names the parameter that is missing, not a number
        or outside its physical range.
        """
        return super().from_dict(obj, where or f"{cls.__name__} parameters")

    @classmethod
    def claims(cls, data: Mapping[str, Any]) -> bool:
        """A written process is this class's when its ``kind`` is :attr:`KIND`."""
        return data.get("kind") == cls.KIND

    @classmethod
    def _check_schema(cls, data: dict[str, Any], at: _At) -> dict[str, Any]:
        """A written ``kind`` (it may be left out) is :attr:`KIND`."""
        kind = data.get("kind", cls.KIND)
        if kind != cls.KIND:
            at.field("kind").fail(
                f"expected {json.dumps(cls.KIND)} ({cls.summary()}), got {json.dumps(kind)[:40]}"
            )
        return super()._check_schema(data, at)

    @classmethod
    def summary(cls) -> str:
        """The class in words: ``the process of roll, ...: K, T_prop, T1, tau``."""
        names = ", ".join(f.name for f in fields(cls))
        return f"the process of {cls.ROLE}: {names}"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters with the model ``kind``; arrays become lists."""
        return {"kind": self.kind, **super().to_dict()}

    # -- shape --------------------------------------------------------------------
    @property
    def kind(self) -> str:
        """Short name of the model class (:attr:`KIND`: ``soiptd`` or ``lateral``)."""
        return self.KIND

    @property
    def batch_size(self) -> int | None:
        """Number of processes in a batch, or ``None`` for a single process."""
        sizes = [np.size(v) for v in self._values() if isinstance(v, np.ndarray)]
        return max(sizes) if sizes else None

    def _values(self) -> list[FloatOrArray]:
        return [getattr(self, f.name) for f in fields(self)]

    def _column(self, name: str) -> NDArray[np.float64]:
        """A parameter as an ``(N,)`` array (``(1,)`` for a single process)."""
        n = self.batch_size or 1
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (n,))

    def lags(self) -> NDArray[np.float64]:
        """Time constants as an ``(N, len(LAGS))`` array."""
        return np.stack([self._column(name) for name in self.LAGS], axis=1)

    def outside_domain(self) -> list[str]:
        """Names of the time parameters outside the seed's domain (single process)."""
        out = []
        for name, (lo, hi) in self.DOMAIN.items():
            value = np.asarray(getattr(self, name))
            if np.any(value < lo) or np.any(value > hi):
                out.append(f"{name}={_show(value)} outside [{lo:g}, {hi:g}] s")
        return out

    # -- linear system views ------------------------------------------------------
    def frequency_response(self, omega: NDArray[np.float64] | float) -> NDArray[np.complex128]:
        """Exact ``G(j omega)`` with the true delay.

        ``omega`` (rad/s) broadcasts against the batch: a single process gives the shape
        of ``omega``; a batch of N gives ``(N,) + omega.shape``.
        """
        w = np.asarray(omega, dtype=float)
        s = 1j * w
        if self.batch_size is None:
            g = getattr(self, "K") * np.exp(-getattr(self, "tau") * s) / s  # noqa: B009
            for name in self.LAGS:
                g = g / (getattr(self, name) * s + 1.0)
            return np.asarray(g, dtype=complex)
        expand = (slice(None),) + (None,) * w.ndim
        g = self._column("K")[expand] * np.exp(-self._column("tau")[expand] * s) / s
        for name in self.LAGS:
            g = g / (self._column(name)[expand] * s + 1.0)
        return np.asarray(g, dtype=complex)

    def frequency_response_each(self, omega: NDArray[np.float64]) -> NDArray[np.complex128]:
        """Process ``i`` of the batch at ``omega[i]`` (any shape for a single process)."""
        w = np.asarray(omega, dtype=float)
        if self.batch_size is None:
            return self.frequency_response(w)
        s = 1j * w
        g = self._column("K") * np.exp(-self._column("tau") * s) / s
        for name in self.LAGS:
            g = g / (self._column(name) * s + 1.0)
        return np.asarray(g, dtype=complex)

    def state_space(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Delay-free controllable realisation ``(A, B, C)`` with ``x[0] = y``.

        States are the output and its derivatives. Shapes: ``A (N, n, n)``,
        ``B (N, n)``, ``C (n,)`` with N = 1 for a single process.
        """
        lags = self.lags()
        n_batch, n_lag = lags.shape
        n = n_lag + 1
        # Denominator s * prod(T_i s + 1) = a_n s^n + ... + a_1 s, normalised by a_n.
        coeffs = np.ones((n_batch, 1))
        for i in range(n_lag):
            coeffs = _polymul_rows(coeffs, np.stack([lags[:, i], np.ones(n_batch)], axis=1))
        coeffs = np.concatenate([coeffs, np.zeros((n_batch, 1))], axis=1)  # times s
        lead = coeffs[:, :1]
        a_mat = np.zeros((n_batch, n, n))
        a_mat[:, np.arange(n - 1), np.arange(1, n)] = 1.0
        a_mat[:, -1, :] = -(coeffs[:, :0:-1] / lead)
        b_vec = np.zeros((n_batch, n))
        b_vec[:, -1] = self._column("K") / lead[:, 0]
        c_vec = np.zeros(n)
        c_vec[0] = 1.0
        return a_mat, b_vec, c_vec

    def time_scale(self) -> float:
        """Slowest time constant (seconds), over the whole batch."""
        return float(np.max(self.lags()))

    def fast_scale(self) -> float:
        """Fastest time constant or positive delay (seconds), over the whole batch.

        A delay below ``1e-9`` of the fastest lag (``tau=1e-308``, say) changes no phase
        the numerics resolve, and is left out here so that the grids stay finite.
        """
        tau = self._column("tau")
        lags = self.lags().min(axis=1)
        counts = tau > 1e-9 * lags
        return float(np.min(np.where(counts, np.minimum(lags, tau), lags)))

    def member(self, index: int) -> Self:
        """Process ``index`` of a batch (the process itself when it is single)."""
        if self.batch_size is None:
            return self
        return type(self)(**{f.name: float(self._column(f.name)[index]) for f in fields(self)})


def _polymul_rows(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise polynomial product (highest power first)."""
    out = np.zeros((a.shape[0], a.shape[1] + b.shape[1] - 1))
    for i in range(a.shape[1]):
        for j in range(b.shape[1]):
            out[:, i + j] += a[:, i] * b[:, j]
    return out


def _describe(name: str) -> str:
    if name == "K":
        return "gain K"
    if name == "tau":
        return "time delay tau"
    return f"time constant {name}"


def _unit(name: str) -> str:
    return "" if name == "K" else " s"


def _worst(value: NDArray[np.float64], lo: float, hi: float) -> str:
    """The first value of ``value`` outside ``[lo, hi]`` (or not positive), as text."""
    flat = np.atleast_1d(value)
    bad = flat[(flat < lo) | (flat > hi)]
    return f"{float((bad if bad.size else flat)[0]):g}"


def _short_repr(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _first(value: NDArray[np.float64], bad: NDArray[np.bool_]) -> str:
    """The first value of ``value`` where ``bad``, as text (``nan``, ``inf``)."""
    return f"{float(np.atleast_1d(value)[np.atleast_1d(bad)][0]):g}"


def _show(value: NDArray[np.float64]) -> str:
    flat = np.atleast_1d(value)
    bad = flat[0] if flat.size == 1 else flat[np.argmin(flat)]
    return f"{float(bad):g}"


@dataclass(frozen=True, kw_only=True)
class InnerProcess(_DelayedProcess):
    """SOIPTD model of an attitude or altitude loop (seed Eq. innerloopdyn).

    ``K e^{-tau s} / (s (T_prop s + 1)(T1 s + 1))``: ``T_prop`` is the ESC/motor time
    constant, ``T1`` the drag time constant, ``tau`` the total loop delay.
    """

    KIND: ClassVar[str] = "soiptd"
    ROLE: ClassVar[str] = "roll, pitch, yaw and altitude"
    LAGS: ClassVar[tuple[str, ...]] = ("T_prop", "T1")
    DOMAIN: ClassVar[dict[str, tuple[float, float]]] = {
        "T_prop": (0.015, 0.3),
        "T1": (0.2, 2.0),
        "tau": (0.0005, 0.03),
    }

    K: FloatOrArray
    T_prop: FloatOrArray
    T1: FloatOrArray
    tau: FloatOrArray


@dataclass(frozen=True, kw_only=True)
class LateralProcess(_DelayedProcess):
    """Lateral motion from tilt to position (seed Eq. sidemotion).

    ``K e^{-tau s} / (s (T2 s + 1))``: ``T2`` is the translational drag time constant.
    The outer MRFT sees it through the closed inner loop (seed Eq. eq_closed_loop_lat).
    """

    KIND: ClassVar[str] = "lateral"
    ROLE: ClassVar[str] = "x and y"
    LAGS: ClassVar[tuple[str, ...]] = ("T2",)
    DOMAIN: ClassVar[dict[str, tuple[float, float]]] = {
        "T2": (0.2, 6.0),
        "tau": (0.0005, 0.15),
    }

    K: FloatOrArray
    T2: FloatOrArray
    tau: FloatOrArray


Process = InnerProcess | LateralProcess


def process_class(loop: str) -> type[InnerProcess | LateralProcess] | None:
    """The process class of the loop ``loop`` (lateral for x/y); ``None``: no such loop."""
    found = find_loop(loop)
    if found is None:
        return None
    return LateralProcess if found.is_lateral else InnerProcess


def check_process_of(loop: str, process: object) -> None:
    """:class:`ProcessError` (field ``process``) unless ``process`` is one of ``loop``'s class.

    An x/y loop needs a :class:`LateralProcess`, the others an :class:`InnerProcess`, and
    a loop has one process (not a batch); an unknown loop name is left to the loop's own
    check.

    >>> try:
    ...     check_process_of("x", InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009))
    ... except ProcessError as err:
    ...     print(err)
    the x loop needs a lateral process (K, T2, tau), not a soiptd one
    """
    want = process_class(loop)
    if want is None:
        return
    if not isinstance(process, want):
        got = getattr(process, "kind", type(process).__name__)
        names = ", ".join(f.name for f in fields(want))
        msg = f"the {loop} loop needs a {want.KIND} process ({names}), not a {got} one"
        raise ProcessError(msg, "process")
    if process.batch_size is not None:
        msg = f"the {loop} loop has one process: its parameters are numbers, not lists"
        raise ProcessError(msg, "process")
