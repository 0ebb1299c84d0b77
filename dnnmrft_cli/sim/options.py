"""What a simulated flight can be asked for: the options of :func:`~dnnmrft_cli.sim.simulate`.

The one place where their defaults and valid ranges are written down: the library
function reads them from :data:`DEFAULTS`, and the command line's option declarations
read their defaults from it too. This module imports nothing heavy (the command line
imports it at start-up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from dnnmrft_cli.errors import PhysicalRangeError, SpecError
from dnnmrft_cli.loops import MRFT_BETA

__all__ = [
    "DEFAULTS",
    "DEFAULT_SCENARIO",
    "DEFAULT_VEHICLE",
    "MAX_FLIGHT_S",
    "MAX_MEMORY_BYTES",
    "RANGES",
    "SCENARIOS",
    "SimulationOptions",
    "check_range",
    "option_of",
    "tag",
]

#: Scenarios :func:`~dnnmrft_cli.sim.simulate` flies.
SCENARIOS = ("hover", "mrft", "figure8", "steps", "waypoints")
DEFAULT_SCENARIO = "figure8"
DEFAULT_VEHICLE = "qdrone"
#: Longest flight [s] (its log is held in memory at the inner-loop rate).
MAX_FLIGHT_S = 900.0
#: Largest memory a flight may take, estimated before anything is allocated [bytes].
MAX_MEMORY_BYTES = 2 << 30

#: Valid ranges of the numeric options: (lowest, highest, unit, what it is).
RANGES: dict[str, tuple[float, float, str, str]] = {
    "lap_s": (1.0, MAX_FLIGHT_S, "s", "the figure-eight lap time"),
    "laps": (1, 1000, "", "the number of figure-eight laps"),
    "hover_s": (2.0, MAX_FLIGHT_S, "s", "the hover length"),
    "mrft_s": (6.0, MAX_FLIGHT_S, "s", "the MRFT flight length"),
    "beta": (-0.99, 0.9, "", "the MRFT beta"),
    "wind_m_s": (0.0, 30.0, "m/s", "the wind speed"),
    "wind_dir_deg": (-360.0, 360.0, "deg", "the wind direction"),
    "log_rate_hz": (0.1, 20_000.0, "Hz", "the log rate"),
    "tilt_limit_deg": (0.0, 89.9, "deg", "the tilt limit"),
    "gm": (1.0, 100.0, "", "the minimum gain margin"),
    "seed": (0, 2**63 - 1, "", "the seed"),
    "payload_at_s": (0.0, MAX_FLIGHT_S, "s", "the payload time"),
}


_OPTION_OF_RANGE = {"hover_s": "duration_s", "mrft_s": "duration_s"}


def tag(err: SpecError, option: str) -> SpecError:
    """``err``, marked as concerning the option ``option`` (see :func:`option_of`)."""
    vars(err)["option"] = option
    return err


def option_of(err: BaseException) -> str | None:
    """The option an error of :func:`~dnnmrft_cli.sim.simulate.simulate` concerns, if known."""
    option = vars(err).get("option")
    return option if isinstance(option, str) else None


def _shown(value: float) -> str:
    return str(value) if isinstance(value, int) else f"{value:g}"


def check_range(name: str, value: float, *, high: float | None = None) -> float:
    """``value`` if it is a finite number in ``RANGES[name]``, else :class:`PhysicalRangeError`.

    ``high`` replaces the range's upper end (the log rate's is the inner-loop rate).
    """
    low, top, unit, what = RANGES[name]
    top = top if high is None else high
    shown_unit = f" {unit}" if unit else ""
    option = _OPTION_OF_RANGE.get(name, name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        msg = f"{what} must be a number, not {value!r}"
        raise tag(SpecError(msg), option)
    if not (math.isfinite(value) and low <= value <= top):
        msg = f"{what} must be in [{_shown(low)}, {_shown(top)}]{shown_unit}, not {_shown(value)}"
        raise tag(PhysicalRangeError(msg), option)
    return value


@dataclass(frozen=True)
class SimulationOptions:
    """How to fly a scenario; every field has its default here and only here.

    Attributes
    ----------
    loop : str
        Loop of the ``mrft`` scenario.
    size_m : tuple of float
        Figure-eight length and width [m].
    lap_s, laps, plane : float, int, str
        Figure-eight lap time [s], number of laps, plane (``xy`` or ``yz``).
    waypoints : str or None
        CSV of ``t,x,y,z[,yaw]`` (``waypoints`` scenario).
    duration_s : float or None
        Length of the whole flight (and its log) of the ``hover`` and ``mrft`` scenarios [s];
        the MRFT test runs from 2 s to 2 s before the end. None: 11 s hover, 10 s MRFT
        (14 s for x and y).
    h, beta : float or None, float
        MRFT relay amplitude (None: the loop's default) and beta.
    structure, gm : str, float or None
        Lateral structure and minimum gain margin of the gains tuned here.
    wind_m_s, wind_model, wind_dir_deg : float, str, float
        Wind speed, model (``steady``, ``gusty``, ``fans``) and the direction it blows
        toward (0 = +x).
    payload, payload_at_s : str or None, float or None
        Vehicle after the payload change (None: the vehicle's ``-payload`` preset) and the
        flight time it is attached (None: no payload).
    log_rate_hz : float or None
        Log rate (None: the inner-loop rate).
    tilt_limit_deg : float or None
        Largest commanded tilt (None: the scenario's; 0: none).
    seed : int
        Noise and gust seed.
    allow_saturation : bool
        Fly a reference beyond the thrust limits (with a warning).

    """

    loop: str = "roll"
    size_m: tuple[float, float] = (3.0, 1.5)
    lap_s: float = 8.0
    laps: int = 1
    plane: str = "xy"
    waypoints: str | None = None
    duration_s: float | None = None
    h: float | None = None
    beta: float = MRFT_BETA
    structure: str = "pd-pd"
    gm: float | None = None
    wind_m_s: float = 0.0
    wind_model: str = "steady"
    wind_dir_deg: float = 0.0
    payload: str | None = None
    payload_at_s: float | None = None
    log_rate_hz: float | None = None
    tilt_limit_deg: float | None = None
    seed: int = 0
    allow_saturation: bool = False

    def check(self) -> None:
        """Refuse values outside their valid ranges (:class:`PhysicalRangeError`)."""
        check_range("lap_s", self.lap_s)
        if isinstance(self.laps, bool) or not isinstance(self.laps, int):
            msg = f"the number of figure-eight laps must be an integer, not {self.laps!r}"
            raise tag(SpecError(msg), "laps")
        check_range("laps", self.laps)
        check_range("beta", self.beta)
        check_range("wind_m_s", self.wind_m_s)
        check_range("wind_dir_deg", self.wind_dir_deg)
        check_range("seed", self.seed)
        if self.tilt_limit_deg is not None:
            check_range("tilt_limit_deg", self.tilt_limit_deg)
        if self.gm is not None:
            check_range("gm", self.gm)
        if self.log_rate_hz is not None:
            check_range("log_rate_hz", self.log_rate_hz)
        if self.structure not in ("pd-pd", "pd-pid"):
            msg = f"the lateral structure must be pd-pd or pd-pid, not '{self.structure}'"
            raise tag(SpecError(msg), "structure")
        if self.payload_at_s is not None:
            check_range("payload_at_s", self.payload_at_s)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The option names."""
        return tuple(f.name for f in fields(cls))


#: The defaults of every option.
DEFAULTS = SimulationOptions()
