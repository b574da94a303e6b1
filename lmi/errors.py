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
  (raised before the solver starts; ``estimate_bytes``, ``available_bytes``, and
  ``levers``: the library arguments that make the blocks smaller, e.g. ``segments``,
  ``step_order``).

The messages name library arguments only; ``studio`` words them as command-line flags
(:meth:`ProblemTooLargeError.with_hint`).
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
    """The estimated memory of an interior-point solve exceeds what the machine has free.

    ``levers`` maps the library arguments that shrink the PSD blocks to what they do
    (``{"segments": "state feedback: more lifted segments, segments=S", ...}``); the message
    ends with them as a hint.  ``problem`` is the message without the hint.
    """

    def __init__(self, message: str, *, estimate_bytes: float, available_bytes: float, levers=None, hint: str | None = None):
        self.problem = message
        self.estimate_bytes = estimate_bytes
        self.available_bytes = available_bytes
        self.levers = dict(levers or {})
        if hint is None:
            hint = f"use smaller blocks ({'; '.join(self.levers.values())}) or a smaller plant" if self.levers else ""
        self.hint = hint
        super().__init__(f"{message}; {hint}" if hint else message)

    def with_hint(self, hint: str) -> "ProblemTooLargeError":
        """The same failure with another hint (e.g. the levers worded as command-line options)."""
        return ProblemTooLargeError(
            self.problem,
            estimate_bytes=self.estimate_bytes,
            available_bytes=self.available_bytes,
            levers=self.levers,
            hint=hint,
        )
