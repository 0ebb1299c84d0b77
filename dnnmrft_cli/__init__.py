"""dnnmrft: relay-feedback (MRFT) identification and tuning of multirotor control loops.

The library is the product; the ``dnnmrft`` command line only parses, calls one of
these functions and renders the frozen result object it returns (as a table or, through
:mod:`dnnmrft_cli.serialise`, as schema'd JSON)::

    >>> import dnnmrft_cli as d
    >>> roll = d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009)
    >>> tuning = d.tune("roll", roll)
    >>> tuning.to_dict()["schema"]
    'dnnmrft.tuning/1'

Public names (see ``docs/api.md``): ``inspect_log``, ``identify``, ``plan``, ``tune``,
``tune_workspace``, ``margins``, ``simulate``, ``replay``, ``report_html``,
``report_rrd`` and their results ``Inspection``, ``Identification``, ``Plan``,
``Tuning``, ``WorkspaceTuning``, ``Margins``, ``SimulationResult``, ``Replay``,
``HtmlReport``, ``RrdReport``; the process and gain types
``InnerProcess``, ``LateralProcess``, ``PidGains``; the loop table ``LOOPS``; the error
root ``DnnMrftError``.

The package follows the pipeline of the paper it implements, one subpackage per stage:
``logs`` (formats in) -> ``mrft`` (limit cycles) -> ``identification`` (DNN-MRFT) ->
``tuning`` -> ``sim`` -> ``report``, with
``plant`` (process models) underneath and ``cli`` on top. Imports flow downwards only.
Names load on first use, so ``import dnnmrft_cli`` (and ``dnnmrft --help``) stays instant.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from dnnmrft_cli.version import __version__

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "DnnMrftError": "dnnmrft_cli.errors",
    "HtmlReport": "dnnmrft_cli.report.html",
    "RrdReport": "dnnmrft_cli.report.rrd",
    "report_html": "dnnmrft_cli.report.html",
    "report_rrd": "dnnmrft_cli.report.rrd",
    "Identification": "dnnmrft_cli.identification.identify_log",
    "Plan": "dnnmrft_cli.identification.plan",
    "WorkspaceTuning": "dnnmrft_cli.tuning.results",
    "identify": "dnnmrft_cli.identification.identify_log",
    "plan": "dnnmrft_cli.identification.plan",
    "tune_workspace": "dnnmrft_cli.tuning.results",
    "InnerProcess": "dnnmrft_cli.plant.models",
    "Inspection": "dnnmrft_cli.mrft.inspection",
    "LOOPS": "dnnmrft_cli.loops",
    "LateralProcess": "dnnmrft_cli.plant.models",
    "Margins": "dnnmrft_cli.tuning.results",
    "PidGains": "dnnmrft_cli.plant.controller",
    "Replay": "dnnmrft_cli.sim.replay",
    "SimulationResult": "dnnmrft_cli.sim.simulate",
    "Tuning": "dnnmrft_cli.tuning.results",
    "inspect_log": "dnnmrft_cli.mrft.inspection",
    "margins": "dnnmrft_cli.tuning.results",
    "replay": "dnnmrft_cli.sim.replay",
    "simulate": "dnnmrft_cli.sim.simulate",
    "tune": "dnnmrft_cli.tuning.results",
}

__all__ = [
    "LOOPS",
    "DnnMrftError",
    "HtmlReport",
    "Identification",
    "InnerProcess",
    "Inspection",
    "LateralProcess",
    "Margins",
    "PidGains",
    "Plan",
    "Replay",
    "RrdReport",
    "SimulationResult",
    "Tuning",
    "WorkspaceTuning",
    "__version__",
    "identify",
    "inspect_log",
    "margins",
    "plan",
    "replay",
    "report_html",
    "report_rrd",
    "simulate",
    "tune",
    "tune_workspace",
]

if TYPE_CHECKING:
    from dnnmrft_cli.errors import DnnMrftError as DnnMrftError
    from dnnmrft_cli.identification.identify_log import Identification as Identification
    from dnnmrft_cli.identification.identify_log import identify as identify
    from dnnmrft_cli.identification.plan import Plan as Plan
    from dnnmrft_cli.identification.plan import plan as plan
    from dnnmrft_cli.loops import LOOPS as LOOPS
    from dnnmrft_cli.mrft.inspection import Inspection as Inspection
    from dnnmrft_cli.mrft.inspection import inspect_log as inspect_log
    from dnnmrft_cli.plant.controller import PidGains as PidGains
    from dnnmrft_cli.plant.models import InnerProcess as InnerProcess
    from dnnmrft_cli.plant.models import LateralProcess as LateralProcess
    from dnnmrft_cli.report.html import HtmlReport as HtmlReport
    from dnnmrft_cli.report.html import report_html as report_html
    from dnnmrft_cli.report.rrd import RrdReport as RrdReport
    from dnnmrft_cli.report.rrd import report_rrd as report_rrd
    from dnnmrft_cli.sim.replay import Replay as Replay
    from dnnmrft_cli.sim.replay import replay as replay
    from dnnmrft_cli.sim.simulate import SimulationResult as SimulationResult
    from dnnmrft_cli.sim.simulate import simulate as simulate
    from dnnmrft_cli.tuning.results import Margins as Margins
    from dnnmrft_cli.tuning.results import Tuning as Tuning
    from dnnmrft_cli.tuning.results import WorkspaceTuning as WorkspaceTuning
    from dnnmrft_cli.tuning.results import margins as margins
    from dnnmrft_cli.tuning.results import tune as tune
    from dnnmrft_cli.tuning.results import tune_workspace as tune_workspace


def __getattr__(name: str) -> Any:  # noqa: ANN401 (any public object)
    module = _EXPORTS.get(name)
    if module is None:
        msg = f"module 'dnnmrft_cli' has no attribute {name!r}"
        raise AttributeError(msg)
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
