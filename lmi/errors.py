"""Typed failures of LMI solves (both are :class:`~periodic.errors.NumericalError`: CLI exit 1).

* :class:`InfeasibleLMIError` -- the solver returned a certificate of infeasibility.
  ``which = "primal"``: the LMIs have no solution (e.g. no common gain for a robust box);
  ``which = "dual"``: the dual problem is infeasible, i.e. the objective is unbounded
  below (for the Riccati-inequality LMI of state feedback: the plant is not
  stabilizable).
* :class:`InaccurateSolveError` -- the solver stopped without a solution of the requested
  accuracy (iteration or time limit, numerical breakdown, insufficient progress).  The
  solver's own status is kept in ``status``.
* :class:`ProblemTooLargeError` -- the interior-point solve would not fit in memory
  (raised before the solver starts; ``estimate_bytes``, ``available_bytes``).
"""

from __future__ import annotations

from periodic.errors import NumericalError

__all__ = ["InfeasibleLMIError", "InaccurateSolveError", "ProblemTooLargeError"]


class InfeasibleLMIError(NumericalError):
    """The solver certified infeasibility of the LMI problem (``which``) or of its dual."""

    def __init__(self, message: str, *, which: str, status: str):
        self.which = which
        self.status = status
        self.message = message
        super().__init__(f"{message} [{which} infeasible; solver status {status}]")

    def explained(self, meaning: str) -> "InfeasibleLMIError":
        """The same failure with what it means for the design in front (``meaning: ...``)."""
        return InfeasibleLMIError(f"{meaning}: {self.message}", which=self.which, status=self.status)


class InaccurateSolveError(NumericalError):
    """The solver returned without a solution of the requested accuracy."""

    def __init__(self, message: str, *, status: str):
        self.status = status
        super().__init__(f"{message} [solver status {status}]")


class ProblemTooLargeError(NumericalError):
    """The estimated memory of an interior-point solve exceeds what the machine has free."""

    def __init__(self, message: str, *, estimate_bytes: float, available_bytes: float):
        self.estimate_bytes = estimate_bytes
        self.available_bytes = available_bytes
        super().__init__(message)
