"""One error hierarchy for the whole package.

Every error a user can cause derives from :class:`DnnMrftError`; the command line turns
it into one line on stderr and exit code 2. Anything else is a bug and keeps its
traceback.
"""

__all__ = [
    "ConstraintError",
    "DnnMrftError",
    "PhysicalRangeError",
    "SpecError",
    "UnstableLoopError",
    "WorkspaceError",
]


class DnnMrftError(Exception):
    """Root of every error the user can cause (bad input, infeasible request)."""


class SpecError(DnnMrftError):
    """A textual specification (``"K=68,T_prop=0.064"``) could not be parsed."""


class PhysicalRangeError(DnnMrftError):
    """A parameter is outside its physical range (e.g. a negative time constant)."""


class ConstraintError(DnnMrftError):
    """Tuning constraints are contradictory or cannot be met by any controller."""


class UnstableLoopError(DnnMrftError):
    """A closed loop that must be stable is not."""


class WorkspaceError(DnnMrftError):
    """The results workspace is missing, unreadable or holds no usable result."""
