"""dnnmrft: relay-feedback (MRFT) identification and tuning of multirotor control loops.

The library is the product; the ``dnnmrft`` command line only parses, calls one of
these functions and renders the frozen result object it returns (as a table or, through
:mod:`dnnmrft_cli.serialise`, as schema'd JSON)::

    >>> import dnnmrft_cli as d
    >>> roll = d.InnerProcess(K=68, T_prop=0.064, T1=0.2494, tau=0.0009)
    >>> tuning = d.tune("roll", roll)
    >>> tuning.to_dict()["schema"]
    'dnnmrft.tuning/3'

Public names (see ``docs/api.md``): ``inspect_log``, ``identify``, ``plan``, ``tune``,
``tune_workspace``, ``margins``, ``simulate``, ``replay``, ``report_html``,
``report_rrd`` and their results ``Inspection``, ``Identification`` (with its
``LoopIdentification`` entries and the ``IdentificationRecord`` the workspace keeps),
``Plan``, ``Tuning``, ``WorkspaceTuning``, ``Margins``, ``SimulationResult``,
``Replay``, ``HtmlReport``, ``RrdReport``; the ``Workspace`` they read and write; the
process and gain types ``InnerProcess``, ``LateralProcess``, ``PidGains`` (one loop's
gains), ``FlightGains`` (every loop's); the loop table ``LOOPS``; the error root
``DnnMrftError`` and its kinds (``SpecError``, ``MissingResultError``, ...).

Calls that read or write results take ``workspace=`` the same way: a ``Workspace``, a
folder path, or ``None`` (``$DNNMRFT_WORKSPACE``, else ``./dnnmrft_results``).

The package follows the pipeline of the paper it implements, one subpackage per stage:
``logs`` (formats in) -> ``mrft`` (limit cycles) -> ``identification`` (DNN-MRFT) ->
``tuning`` -> ``sim`` -> ``report``, with
``plant`` (process models) underneath, ``workflows`` (the one layer that reads and
writes the workspace) above them and ``cli`` on top. Imports flow downwards only.
Names load on first use, so ``import dnnmrft_cli`` (and ``dnnmrft --help``) stays instant.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from dnnmrft_cli.version import __version__

#: Public name -> the module that defines it.
_EXPORTS: dict[str, str] = {
    "ConstraintError": "dnnmrft_cli.errors",
    "DnnMrftError": "dnnmrft_cli.errors",
    "MissingResultError": "dnnmrft_cli.errors",
    "ModelFileError": "dnnmrft_cli.errors",
    "NothingUsableError": "dnnmrft_cli.errors",
    "PhysicalRangeError": "dnnmrft_cli.errors",
    "ProcessError": "dnnmrft_cli.errors",
    "ResourceLimitError": "dnnmrft_cli.errors",
    "ResultFormatError": "dnnmrft_cli.errors",
    "SpecError": "dnnmrft_cli.errors",
    "UnknownLoopError": "dnnmrft_cli.errors",
    "UnstableLoopError": "dnnmrft_cli.errors",
    "WorkspaceError": "dnnmrft_cli.errors",
    "LoopIdentification": "dnnmrft_cli.identification.identify",
    "Identification": "dnnmrft_cli.identification.identify_log",
    "IdentificationRecord": "dnnmrft_cli.identification.identify_log",
    "Plan": "dnnmrft_cli.identification.plan",
    "LOOPS": "dnnmrft_cli.loops",
    "Inspection": "dnnmrft_cli.mrft.inspection",
    "inspect_log": "dnnmrft_cli.mrft.inspection",
    "PidGains": "dnnmrft_cli.plant.controller",
    "InnerProcess": "dnnmrft_cli.plant.models",
    "LateralProcess": "dnnmrft_cli.plant.models",
    "HtmlReport": "dnnmrft_cli.report.html",
    "report_html": "dnnmrft_cli.workflows.report",
    "RrdReport": "dnnmrft_cli.report.rrd",
    "report_rrd": "dnnmrft_cli.workflows.report",
    "FlightGains": "dnnmrft_cli.sim.flight",
    "Replay": "dnnmrft_cli.sim.replay",
    "SimulationResult": "dnnmrft_cli.sim.simulate",
    "simulate": "dnnmrft_cli.sim.simulate",
    "Margins": "dnnmrft_cli.tuning.results",
    "Tuning": "dnnmrft_cli.tuning.results",
    "WorkspaceTuning": "dnnmrft_cli.tuning.results",
    "identify": "dnnmrft_cli.workflows.identify",
    "plan": "dnnmrft_cli.workflows.plan",
    "replay": "dnnmrft_cli.workflows.replay",
    "margins": "dnnmrft_cli.workflows.tune",
    "tune": "dnnmrft_cli.workflows.tune",
    "tune_workspace": "dnnmrft_cli.workflows.tune",
    "Workspace": "dnnmrft_cli.workspace",
}

__all__ = [
    "LOOPS",
    "ConstraintError",
    "DnnMrftError",
    "FlightGains",
    "HtmlReport",
    "Identification",
    "IdentificationRecord",
    "InnerProcess",
    "Inspection",
    "LateralProcess",
    "LoopIdentification",
    "Margins",
    "MissingResultError",
    "ModelFileError",
    "NothingUsableError",
    "PhysicalRangeError",
    "PidGains",
    "Plan",
    "ProcessError",
    "Replay",
    "ResourceLimitError",
    "ResultFormatError",
    "RrdReport",
    "SimulationResult",
    "SpecError",
    "Tuning",
    "UnknownLoopError",
    "UnstableLoopError",
    "Workspace",
    "WorkspaceError",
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
    from dnnmrft_cli.errors import ConstraintError as ConstraintError
    from dnnmrft_cli.errors import DnnMrftError as DnnMrftError
    from dnnmrft_cli.errors import MissingResultError as MissingResultError
    from dnnmrft_cli.errors import ModelFileError as ModelFileError
    from dnnmrft_cli.errors import NothingUsableError as NothingUsableError
    from dnnmrft_cli.errors import PhysicalRangeError as PhysicalRangeError
    from dnnmrft_cli.errors import ProcessError as ProcessError
    from dnnmrft_cli.errors import ResourceLimitError as ResourceLimitError
    from dnnmrft_cli.errors import ResultFormatError as ResultFormatError
    from dnnmrft_cli.errors import SpecError as SpecError
    from dnnmrft_cli.errors import UnknownLoopError as UnknownLoopError
    from dnnmrft_cli.errors import UnstableLoopError as UnstableLoopError
    from dnnmrft_cli.errors import WorkspaceError as WorkspaceError
    from dnnmrft_cli.identification.identify import LoopIdentification as LoopIdentification
    from dnnmrft_cli.identification.identify_log import Identification as Identification
    from dnnmrft_cli.identification.identify_log import IdentificationRecord as IdentificationRecord
    from dnnmrft_cli.identification.plan import Plan as Plan
    from dnnmrft_cli.loops import LOOPS as LOOPS
    from dnnmrft_cli.mrft.inspection import Inspection as Inspection
    from dnnmrft_cli.mrft.inspection import inspect_log as inspect_log
    from dnnmrft_cli.plant.controller import PidGains as PidGains
    from dnnmrft_cli.plant.models import InnerProcess as InnerProcess
    from dnnmrft_cli.plant.models import LateralProcess as LateralProcess
    from dnnmrft_cli.report.html import HtmlReport as HtmlReport
    from dnnmrft_cli.report.rrd import RrdReport as RrdReport
    from dnnmrft_cli.sim.flight import FlightGains as FlightGains
    from dnnmrft_cli.sim.replay import Replay as Replay
    from dnnmrft_cli.sim.simulate import SimulationResult as SimulationResult
    from dnnmrft_cli.sim.simulate import simulate as simulate
    from dnnmrft_cli.tuning.results import Margins as Margins
    from dnnmrft_cli.tuning.results import Tuning as Tuning
    from dnnmrft_cli.tuning.results import WorkspaceTuning as WorkspaceTuning
    from dnnmrft_cli.workflows.identify import identify as identify
    from dnnmrft_cli.workflows.plan import plan as plan
    from dnnmrft_cli.workflows.replay import replay as replay
    from dnnmrft_cli.workflows.report import report_html as report_html
    from dnnmrft_cli.workflows.report import report_rrd as report_rrd
    from dnnmrft_cli.workflows.tune import margins as margins
    from dnnmrft_cli.workflows.tune import tune as tune
    from dnnmrft_cli.workflows.tune import tune_workspace as tune_workspace
    from dnnmrft_cli.workspace import Workspace as Workspace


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
