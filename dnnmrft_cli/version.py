"""The package version (one place: the package root, the command line and the logs it writes)."""

__all__ = ["__version__"]

__version__ = "0.1.0"
