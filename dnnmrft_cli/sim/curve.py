"""Reference curves: the geometry a flight is compared against (contouring error).

A :class:`Curve` is a parametric curve ``p(u)`` in 3-D world coordinates [m] over
``u_min <= u <= u_max`` with exact first and second derivatives in ``u``. A closed curve
(``closed = True``) has ``p(u_min) == p(u_max)`` and is periodic in ``u``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from dnnmrft_cli.errors import SpecError

__all__ = ["Curve", "GeronoCurve", "PointCurve", "PolylineCurve", "plane_axes"]

#: World axes (x = 0, y = 1, z = 2) spanned by each trajectory plane: (long axis, short axis).
_PLANES: dict[str, tuple[int, int]] = {"xy": (1, 0), "yz": (1, 2)}


def plane_axes(plane: str) -> tuple[int, int]:
    """World axis indices ``(long, short)`` of a figure-eight in ``plane`` (``xy`` or ``yz``).

    The long axis of the seed's Eq. TrajGen is y (``p_y = r cos sigma``) and the short one
    x (``p_x = r sin(2 sigma) / 2``); the vertical figure-eight keeps y long and uses z.
    """
    try:
        return _PLANES[plane]
    except KeyError as err:
        known = ", ".join(_PLANES)
        msg = f"unknown plane {plane!r} (known: {known})"
        raise SpecError(msg) from err


class Curve(Protocol):
    """A parametric curve with exact derivatives; arrays of ``u`` give ``(n, 3)`` arrays."""

    @property
    def closed(self) -> bool:
        """Whether the curve is periodic in ``u``."""
        ...

    @property
    def u_min(self) -> float:
        """First parameter value."""
        ...

    @property
    def u_max(self) -> float:
        """Last parameter value."""
        ...

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions ``p(u)``, shape ``(n, 3)`` [m]."""
        ...

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """First derivatives ``dp/du``, shape ``(n, 3)``."""
        ...

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Second derivatives ``d2p/du2``, shape ``(n, 3)``."""
        ...


@dataclass(frozen=True)
class GeronoCurve:
    """Lemniscate of Gerono (seed Eq. TrajGen) with ``u = sigma`` in ``[0, 2 pi]``.

    ``p = centre + (length / 2) cos(u) e_long + (width / 2) sin(2u) e_short``: the seed's
    ``3 x 1.5 m`` figure-eight is ``length = 3``, ``width = 1.5`` (``r = 1.5``).
    """

    length: float
    width: float
    plane: str = "xy"
    centre: tuple[float, float, float] = (0.0, 0.0, 1.0)
    closed: bool = True
    u_min: float = 0.0
    u_max: float = 2.0 * np.pi

    def _assemble(
        self, long: NDArray[np.float64], short: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        a_long, a_short = plane_axes(self.plane)
        out = np.zeros((long.shape[0], 3))
        out[:, a_long] = long
        out[:, a_short] = short
        return out

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions on the figure-eight."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        p = self._assemble(0.5 * self.length * np.cos(u), 0.5 * self.width * np.sin(2.0 * u))
        out: NDArray[np.float64] = p + np.asarray(self.centre, dtype=float)
        return out

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``dp/dsigma``."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return self._assemble(-0.5 * self.length * np.sin(u), self.width * np.cos(2.0 * u))

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """``d2p/dsigma2``."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return self._assemble(-0.5 * self.length * np.cos(u), -2.0 * self.width * np.sin(2.0 * u))


@dataclass(frozen=True)
class PolylineCurve:
    """Straight segments through ``vertices`` (shape ``(m, 3)``), ``u`` = vertex index."""

    vertices: NDArray[np.float64]
    closed: bool = False

    @property
    def u_min(self) -> float:
        """First vertex."""
        return 0.0

    @property
    def u_max(self) -> float:
        """Last vertex."""
        return float(len(self.vertices) - 1)

    def _segment(self, u: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        u = np.clip(np.atleast_1d(np.asarray(u, dtype=float)), self.u_min, self.u_max)
        i = np.minimum(np.floor(u).astype(np.intp), len(self.vertices) - 2)
        return i, u - i

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Positions along the segments."""
        i, f = self._segment(u)
        v = np.asarray(self.vertices, dtype=float)
        out: NDArray[np.float64] = v[i] + f[:, None] * (v[i + 1] - v[i])
        return out

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Segment directions (constant per segment)."""
        i, _ = self._segment(u)
        v = np.asarray(self.vertices, dtype=float)
        out: NDArray[np.float64] = v[i + 1] - v[i]
        return out

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Zero inside segments."""
        return np.zeros((np.atleast_1d(u).shape[0], 3))


@dataclass(frozen=True)
class PointCurve:
    """A single point (hover): every ``u`` maps to ``position``."""

    position: tuple[float, float, float]
    closed: bool = False
    u_min: float = 0.0
    u_max: float = 0.0

    def point(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """The point, repeated."""
        n = np.atleast_1d(u).shape[0]
        return np.tile(np.asarray(self.position, dtype=float), (n, 1))

    def d1(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Zero."""
        return np.zeros((np.atleast_1d(u).shape[0], 3))

    def d2(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Zero."""
        return np.zeros((np.atleast_1d(u).shape[0], 3))
