"""Errors raised by the tuning loop; all are :class:`~auvlab.errors.AuvlabError` subclasses."""

from __future__ import annotations

from auvlab.errors import AuvlabError

__all__ = ["TuningError", "AdvisorError", "LLMTransportError", "ReplayMissError", "RunFolderError"]


class TuningError(AuvlabError):
    """Base class of the errors raised by :mod:`auvlab.tuning`."""


class AdvisorError(TuningError):
    """An advisor could not produce a usable proposal.

    Args:
        message: what failed.
        n_attempts: how many model calls were made (after HTTP retries).
        last_completion: the last text the model returned, if any (already redacted).
    """

    def __init__(self, message: str, n_attempts: int = 0, last_completion: str | None = None):
        self.n_attempts = n_attempts
        self.last_completion = last_completion
        super().__init__(message)


class LLMTransportError(AdvisorError):
    """The model endpoint failed (timeout, connection, 429/5xx) after every retry."""


class ReplayMissError(AdvisorError):
    """A replay-only run asked a request that the recorded transcript does not hold."""


class RunFolderError(TuningError):
    """The run folder cannot be used (records from another run, or existing records without resume).

    Args:
        path: the offending folder or file.
        message: what is wrong and what to do.
    """

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}")
