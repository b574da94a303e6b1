"""Periodic Studio core: periodic state-space models and their mathematics.

Nothing here imports the rest of the studio.  Conventions (time index, shift, feedback
sign, Floquet and H2 definitions) are those of DESIGN.md and are restated in every
function's docstring.

>>> from periodic import floquet, h2_norm, h2_state_feedback
"""

from .closed_loop import dynamic_output_feedback_loop, state_feedback_loop, static_output_feedback_loop
from .continuous_lyapunov import continuous_h2_norm, continuous_periodic_lyapunov
from .continuous_riccati import continuous_periodic_riccati
from .continuous_simulation import forced_response_continuous, white_noise_response_continuous
from .design import Certificate, DesignResult, certify
from .discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from .discrete_riccati import periodic_riccati, periodic_riccati_filter
from .discretize import sampled_noise_covariance, zoh_discretize
from .errors import (
    ConvergenceError,
    InvalidArgumentError,
    NotStabilizingError,
    NumericalError,
    PeriodicStudioError,
    SelfCheckError,
    UnstableSystemError,
)
from .floquet import FloquetResult, floquet
from .h2 import h2_norm
from .h2_design import h2_output_feedback, h2_state_feedback, periodic_kalman
from .identification import identify
from .lifting import cyclic_reformulation, from_statespace, frozen_statespace, lift
from .output_feedback import periodic_output_feedback
from .simulation import simulate, white_noise_response
from .systems import ContinuousPeriodicSystem, DiscretePeriodicSystem, MechanicalSystem

__all__ = [
    "ContinuousPeriodicSystem",
    "DiscretePeriodicSystem",
    "MechanicalSystem",
    "FloquetResult",
    "floquet",
    "h2_norm",
    "continuous_h2_norm",
    "periodic_lyapunov_forward",
    "periodic_lyapunov_reverse",
    "continuous_periodic_lyapunov",
    "periodic_riccati",
    "periodic_riccati_filter",
    "continuous_periodic_riccati",
    "zoh_discretize",
    "sampled_noise_covariance",
    "simulate",
    "white_noise_response",
    "forced_response_continuous",
    "white_noise_response_continuous",
    "lift",
    "cyclic_reformulation",
    "from_statespace",
    "frozen_statespace",
    "state_feedback_loop",
    "static_output_feedback_loop",
    "dynamic_output_feedback_loop",
    "h2_state_feedback",
    "h2_output_feedback",
    "periodic_kalman",
    "periodic_output_feedback",
    "identify",
    "Certificate",
    "DesignResult",
    "certify",
    "PeriodicStudioError",
    "InvalidArgumentError",
    "NumericalError",
    "UnstableSystemError",
    "NotStabilizingError",
    "ConvergenceError",
    "SelfCheckError",
]
