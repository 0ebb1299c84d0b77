"""The identification domains (seed "Identification Steps" step 1).

A domain is a box of time parameters: the inner (SOIPTD) box of ``T_prop``, ``T1`` and
``tau`` serves roll, pitch and altitude (the seed gives them the same ranges); the
lateral box of ``T2`` and ``tau`` is the outer process, seen through a closed inner
loop. The gain ``K`` is not a domain axis: it is recovered from the MRFT amplitude.

Time constants and delays spread over decades and the joint cost depends on their
ratios, so grids are log-spaced and random points log-uniform.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.errors import SpecError
from dnnmrft_cli.plant.models import InnerProcess, LateralProcess
from dnnmrft_cli.serialise import Result

__all__ = ["INNER_BOX", "LATERAL_BOX", "Box", "DomainName"]

DomainName = Literal["inner", "lateral"]
Array = NDArray[np.float64]
#: Most points one grid or sample may hold (bounded memory for a mistaken argument).
MAX_POINTS = 1_000_000


@dataclass(frozen=True)
class Box(Result):
    """A box of positive parameters ``names[i]`` in ``[lows[i], highs[i]]`` (seconds).

    Points are rows of an ``(N, len(names))`` array, columns in the order of ``names``.
    """

    domain: DomainName
    names: tuple[str, ...]
    lows: tuple[float, ...]
    highs: tuple[float, ...]

    def __post_init__(self) -> None:
        if not len(self.names) == len(self.lows) == len(self.highs) >= 1:
            msg = "a domain box needs one low and one high bound per parameter"
            raise SpecError(msg)
        for name, lo, hi in zip(self.names, self.lows, self.highs, strict=True):
            if not 0 < lo < hi < math.inf:
                msg = f"domain bounds of {name} must satisfy 0 < low < high, got [{lo:g}, {hi:g}]"
                raise SpecError(msg)

    @property
    def dimension(self) -> int:
        """Number of parameters."""
        return len(self.names)

    def grid(self, per_axis: int) -> Array:
        """``per_axis ** dimension`` log-spaced points, corners included, the last axis fastest."""
        if per_axis < 1 or per_axis**self.dimension > MAX_POINTS:
            msg = (
                f"a grid takes 1 to {_most_per_axis(self.dimension)} points per axis, "
                f"got {per_axis}"
            )
            raise SpecError(msg)
        if per_axis == 1:
            axes = [np.array([math.sqrt(lo * hi)]) for lo, hi in self._bounds()]
        else:
            axes = [np.geomspace(lo, hi, per_axis) for lo, hi in self._bounds()]
        mesh = np.meshgrid(*axes, indexing="ij")
        return np.stack([m.reshape(-1) for m in mesh], axis=1)

    def sample(self, rng: np.random.Generator, n: int) -> Array:
        """``n`` points drawn log-uniform (independently per axis) from ``rng``."""
        if not 0 <= n <= MAX_POINTS:
            msg = f"a sample takes 0 to {MAX_POINTS} points, got {n}"
            raise SpecError(msg)
        low = np.log(np.array(self.lows))
        high = np.log(np.array(self.highs))
        return np.asarray(np.exp(rng.uniform(low, high, size=(n, self.dimension))))

    def contains(self, points: ArrayLike, rtol: float = 1e-9) -> NDArray[np.bool_]:
        """Whether each row of ``points`` (or a single point) lies in the box, to ``rtol``."""
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (self.dimension,):
            msg = f"a point of the {self.domain} domain has {self.dimension} parameters"
            raise SpecError(msg)
        lows = np.array(self.lows) * (1 - rtol)
        highs = np.array(self.highs) * (1 + rtol)
        return np.asarray(np.all((p >= lows) & (p <= highs), axis=-1))

    def point(self, process: InnerProcess | LateralProcess) -> Array:
        """The parameters of a single ``process`` in the order of ``names``."""
        return np.array([float(getattr(process, name)) for name in self.names])

    def process(self, point: ArrayLike, K: float = 1.0) -> InnerProcess | LateralProcess:
        """The process of one ``point`` with gain ``K``."""
        values = self._values(np.asarray(point, dtype=float))
        if self.domain == "inner":
            return InnerProcess(K=K, **values)
        return LateralProcess(K=K, **values)

    def inner_processes(self, points: ArrayLike, K: float = 1.0) -> tuple[InnerProcess, ...]:
        """Inner processes of the rows of ``points`` (inner box only)."""
        if self.domain != "inner":
            msg = "inner processes come from the inner domain"
            raise SpecError(msg)
        return tuple(InnerProcess(K=K, **self._values(row)) for row in np.atleast_2d(points))

    def lateral_processes(self, points: ArrayLike, K: float = 1.0) -> tuple[LateralProcess, ...]:
        """Lateral (outer) processes of the rows of ``points`` (lateral box only)."""
        if self.domain != "lateral":
            msg = "lateral processes come from the lateral domain"
            raise SpecError(msg)
        return tuple(LateralProcess(K=K, **self._values(row)) for row in np.atleast_2d(points))

    def _values(self, row: Array) -> dict[str, float]:
        values = np.asarray(row, dtype=float).reshape(-1)
        if values.shape != (self.dimension,):
            msg = f"a point of the {self.domain} domain has {self.dimension} parameters"
            raise SpecError(msg)
        return {name: float(v) for name, v in zip(self.names, values, strict=True)}

    def _bounds(self) -> list[tuple[float, float]]:
        return list(zip(self.lows, self.highs, strict=True))


def _most_per_axis(dimension: int) -> int:
    return math.floor(math.pow(MAX_POINTS, 1.0 / dimension) + 1e-9)


def _box(domain: DomainName, table: dict[str, tuple[float, float]]) -> Box:
    names = tuple(table)
    return Box(domain, names, tuple(table[n][0] for n in names), tuple(table[n][1] for n in names))


#: The seed's attitude/altitude domain: T_prop [0.015, 0.3], T1 [0.2, 2], tau [0.0005, 0.03] s.
INNER_BOX = _box("inner", InnerProcess.DOMAIN)
#: The seed's lateral domain: T2 [0.2, 6], tau [0.0005, 0.15] s.
LATERAL_BOX = _box("lateral", LateralProcess.DOMAIN)
