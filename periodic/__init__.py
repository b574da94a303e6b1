"""Periodic Studio core: periodic state-space models and their mathematics.

Nothing here imports the rest of the studio.  See DESIGN.md for the conventions
(time index, shift, feedback sign, Floquet and H2 definitions).
"""

from .errors import (
    ConvergenceError,
    InvalidArgumentError,
    NotStabilizingError,
    NumericalError,
    PeriodicStudioError,
    SelfCheckError,
    UnstableSystemError,
)
from .systems import ContinuousPeriodicSystem, DiscretePeriodicSystem, MechanicalSystem

__all__ = [
    "ContinuousPeriodicSystem",
    "DiscretePeriodicSystem",
    "MechanicalSystem",
    "PeriodicStudioError",
    "InvalidArgumentError",
    "NumericalError",
    "UnstableSystemError",
    "NotStabilizingError",
    "ConvergenceError",
    "SelfCheckError",
]
