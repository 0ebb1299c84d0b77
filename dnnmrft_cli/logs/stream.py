"""Canonical channels on one time base (:class:`Stream`), as the log writer takes them."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dnnmrft_cli.logs.base import LogError
from dnnmrft_cli.logs.profiles import CANONICAL_CHANNELS
from dnnmrft_cli.loops import MARKER_CODES

__all__ = ["LOOP_NAMES", "START_NS", "Stream", "nanoseconds", "quaternion_from_euler"]

#: Default log time of the first sample [ns since the epoch] (2023-11-14 22:13:20 UTC).
START_NS = 1_700_000_000_000_000_000
#: Marker code -> the loop's name (``""`` for none).
LOOP_NAMES = {0: "", **{code: name for name, code in MARKER_CODES.items()}}


@dataclass(frozen=True, eq=False)
class Stream:
    """Canonical channels sampled on one time base.

    Parameters
    ----------
    t : NDArray[float64]
        Sample times [s], strictly increasing (by 1 ns at least); ``t = 0`` is logged at
        ``start_ns``.
    channels : Mapping[str, NDArray[float64]]
        Canonical channel name -> values at ``t``. ``mrft`` holds loop codes (integers
        0 to 6, as floats or ints). The arrays are copied (read-only).

    Raises
    ------
    LogError
        For an unknown channel name, a shape that is not ``t``'s, times that are not finite
        and strictly increasing, or a marker value that is not a loop code.

    """

    t: NDArray[np.float64]
    channels: Mapping[str, NDArray[np.float64]]

    def __post_init__(self) -> None:
        t = _frozen(self.t)
        if t.ndim != 1:
            msg = f"t must be one-dimensional, not of shape {t.shape}"
            raise LogError(msg)
        if not np.all(np.isfinite(t)) or np.any(np.diff(nanoseconds(t)) <= 0):
            msg = "t must be finite and strictly increasing (by 1 ns at least)"
            raise LogError(msg)
        unknown = sorted(set(self.channels) - set(CANONICAL_CHANNELS))
        if unknown:
            msg = f"not canonical channels: {', '.join(unknown)}"
            raise LogError(msg)
        channels = {name: _frozen(values) for name, values in self.channels.items()}
        for name, values in channels.items():
            if values.shape != t.shape:
                msg = f"channel {name} has shape {values.shape}, t has {t.shape}"
                raise LogError(msg)
        marker = channels.get("mrft")
        codes = np.arange(len(LOOP_NAMES))
        if marker is not None and not np.all(np.isin(marker, codes)):
            bad = np.unique(marker[~np.isin(marker, codes)])[:3].tolist()
            msg = f"mrft holds loop codes 0 to {codes[-1]} (MARKER_CODES), not {bad}"
            raise LogError(msg)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "channels", channels)


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    array.flags.writeable = False
    return array


def nanoseconds(t: NDArray[np.float64]) -> NDArray[np.int64]:
    """Times [s] as integer nanoseconds."""
    return np.round(t * 1e9).astype(np.int64)


def quaternion_from_euler(
    roll: ArrayLike, pitch: ArrayLike, yaw: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The quaternion of the ZYX (yaw, then pitch, then roll) rotation, elementwise.

    Parameters
    ----------
    roll, pitch, yaw : ArrayLike
        Euler angles [rad] (numbers or arrays that broadcast together).

    Returns
    -------
    tuple of NDArray[float64]
        ``(x, y, z, w)``, a unit quaternion; the readers' ``quaternion_roll``,
        ``quaternion_pitch`` and ``quaternion_yaw`` give the angles back for pitch in
        ``(-pi/2, pi/2)`` and roll, yaw in ``(-pi, pi]`` (to ~1e-16 / cos(pitch): roll and
        yaw are lost at gimbal lock).

    """
    half = [np.asarray(angle, dtype=np.float64) / 2 for angle in (roll, pitch, yaw)]
    (cr, cp, cy), (sr, sp, sy) = (np.cos(a) for a in half), (np.sin(a) for a in half)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )
