"""The one family of errors that auvlab raises.

Library code raises these and never prints or exits; only :mod:`auvlab.cli` turns them into a
one-line message and exit status 2.
"""

from __future__ import annotations

__all__ = ["AuvlabError", "ConfigError", "DataFileError", "SimulationError"]


class AuvlabError(Exception):
    """Base class of every error auvlab raises on purpose."""


class ConfigError(AuvlabError, ValueError):
    """A configuration value is invalid.

    Args:
        field: dotted name of the offending field (``"sea.preset"``), or a file path.
        message: what is wrong and, where possible, what would be right.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class DataFileError(AuvlabError, OSError):
    """A data file is missing, unreadable or lacks what auvlab needs from it."""

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")


class SimulationError(AuvlabError, RuntimeError):
    """The simulation reached a state it cannot continue from (e.g. a non-finite state)."""
