"""The simulator's own error: a flight that had to succeed did not."""

from __future__ import annotations

from dnnmrft_cli.errors import DnnMrftError

__all__ = ["SimulationError"]


class SimulationError(DnnMrftError):
    """A flight the simulator needs (a linearisation check, say) failed (exit 2)."""
