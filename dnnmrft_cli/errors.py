"""One error hierarchy for the whole package, and the exit code of each kind.

Every error a user can cause derives from :class:`DnnMrftError`; the command line turns
it into one ``error:`` line on stderr and the class's :attr:`~DnnMrftError.exit_code`.
Anything else is a bug and keeps its traceback (exit 1).

=====  ==================================================================
code   meaning
=====  ==================================================================
0      success (also ``inspect`` of a log with no MRFT segment: a finding)
1      internal error (a bug: the traceback is kept)
2      usage or bad input (unreadable file, bad option or value)
3      the log holds nothing usable for the command (no segment, too few cycles)
4      a result the command needs is missing (empty workspace, no inner loop)
5      a model file is missing, corrupt or tampered with
130    interrupted (Ctrl-C)
=====  ==================================================================
"""

from typing import ClassVar

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_INTERRUPTED",
    "EXIT_MISSING_RESULT",
    "EXIT_MODEL",
    "EXIT_NOTHING_USABLE",
    "EXIT_OK",
    "ConstraintError",
    "DnnMrftError",
    "MissingResultError",
    "ModelFileError",
    "NothingUsableError",
    "PhysicalRangeError",
    "ProcessError",
    "ResourceLimitError",
    "ResultFormatError",
    "SpecError",
    "UnknownLoopError",
    "UnstableLoopError",
    "WorkspaceError",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2
EXIT_NOTHING_USABLE = 3
EXIT_MISSING_RESULT = 4
EXIT_MODEL = 5
EXIT_INTERRUPTED = 130


class DnnMrftError(Exception):
    """Root of every error the user can cause (bad input, infeasible request)."""

    #: Exit code of the command line for this kind of error.
    exit_code: ClassVar[int] = EXIT_BAD_INPUT


class SpecError(DnnMrftError):
    """A textual specification (``"K=68,T_prop=0.064"``) or option could not be used."""


class PhysicalRangeError(SpecError):
    """A parameter is outside its physical range (e.g. a negative time constant)."""


class ProcessError(PhysicalRangeError):
    """A process refused: a parameter not finite or outside its range, or the wrong class.

    ``field`` names the parameter (``K``), or ``process`` for a process of the wrong class
    for its loop; a result file's reader reports the error at that field.
    """

    def __init__(self, message: str, field: str = "") -> None:
        super().__init__(message)
        self.field = field


class ResourceLimitError(SpecError):
    """A requested size (duration, rate, count, file size) exceeds what the tool allows."""


class UnknownLoopError(SpecError):
    """A loop name that is none of the loops or their aliases (``loops.loop_named``)."""


class ConstraintError(DnnMrftError):
    """Tuning constraints are contradictory or cannot be met by any controller."""


class UnstableLoopError(DnnMrftError):
    """A closed loop that must be stable is not."""


class WorkspaceError(DnnMrftError):
    """A results workspace file is unreadable, malformed or cannot be written."""


class ResultFormatError(WorkspaceError, SpecError):
    """A stored result does not have the form its type reads.

    The message names the file (or what was read) and the field path, e.g.
    ``dnnmrft_results/tuning/roll.json: field margins.gain_margin: expected a number,
    got "abc"``, or says which schema version the file is and which the tool reads.
    A workspace file and a result handed in as input (a gains file, a process table)
    alike: it is also a :class:`SpecError`.
    """


class NothingUsableError(DnnMrftError):
    """The log was read, but holds nothing the command can use (no MRFT segment...)."""

    exit_code: ClassVar[int] = EXIT_NOTHING_USABLE


class MissingResultError(WorkspaceError):
    """A result the command needs is not in the workspace (no identification yet...)."""

    exit_code: ClassVar[int] = EXIT_MISSING_RESULT


class ModelFileError(DnnMrftError):
    """A shipped model file is missing, corrupt, or does not match its card."""

    exit_code: ClassVar[int] = EXIT_MODEL
