"""Typed exceptions shared by the whole studio.

Two families, because callers react differently to them:

* :class:`InvalidArgumentError` (a ``ValueError``) -- the caller passed something
  malformed (wrong shape, NaN, non-square matrix, unknown name).  It always names
  the offending argument.  The command line maps it to exit status 2.
* :class:`NumericalError` (an ``ArithmeticError``) -- the input was well formed but
  the mathematics failed: a non-stabilizable plant, an unstable system whose H2 norm
  is infinite, a solver that did not converge, a self-check that failed.  The command
  line maps it to exit status 1.
"""

from __future__ import annotations

__all__ = [
    "PeriodicStudioError",
    "InvalidArgumentError",
    "NumericalError",
    "UnstableSystemError",
    "NotStabilizingError",
    "ConvergenceError",
    "SelfCheckError",
]


class PeriodicStudioError(Exception):
    """Base class of every error raised on purpose by the studio."""


class InvalidArgumentError(PeriodicStudioError, ValueError):
    """An argument is malformed.  ``argument`` names it."""

    def __init__(self, argument: str, message: str):
        self.argument = argument
        self.message = message
        super().__init__(f"{argument}: {message}")

    def __reduce__(self):  # picklable, so that it crosses process boundaries intact
        return (type(self), (self.argument, self.message))


class NumericalError(PeriodicStudioError, ArithmeticError):
    """A well-formed problem could not be solved to the promised accuracy."""


class UnstableSystemError(NumericalError):
    """The system is not asymptotically stable where stability is required."""


class NotStabilizingError(NumericalError):
    """No stabilizing solution exists (or the one found does not stabilize)."""


class ConvergenceError(NumericalError):
    """An iterative method did not reach its tolerance."""


class SelfCheckError(NumericalError):
    """A computed result failed its own a-posteriori check (residual, Liouville...)."""
