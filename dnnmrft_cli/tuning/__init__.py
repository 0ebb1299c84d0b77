"""Optimal tuning (ISE through homogeneous tuning rules) and stability margins (seed V)."""
