"""Periodic Studio core: periodic state-space models and their mathematics.

Layers, lowest first (each imports only the layers before it; see ARCHITECTURE.md):
:mod:`periodic.errors` and :mod:`periodic.validation` → :mod:`periodic.linalg` →
:mod:`periodic.systems` → :mod:`periodic.equations` → :mod:`periodic.analysis`,
:mod:`periodic.transforms` → :mod:`periodic.design`, :mod:`periodic.simulation` →
:mod:`periodic.identification`.  Nothing here imports the rest of the studio.
Conventions (time index, shift, feedback sign, Floquet and H2 definitions) are those of
DESIGN.md and are restated in every function's docstring.

>>> from periodic import floquet, h2_norm, h2_state_feedback
"""

from periodic.analysis.floquet import FloquetResult, floquet
from periodic.analysis.h2 import continuous_h2_norm, h2_norm, h2_undefined_reason
from periodic.analysis.hinf import HinfNorm, continuous_hinf_norm, discrete_hinf_norm, hinf_norm, peak_gain
from periodic.design.certificate import Certificate, DesignResult, certify
from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback, periodic_kalman
from periodic.design.static_output_feedback import periodic_output_feedback
from periodic.equations.continuous_lyapunov import continuous_periodic_lyapunov
from periodic.equations.continuous_riccati import continuous_periodic_riccati
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.equations.discrete_riccati import periodic_riccati, periodic_riccati_filter
from periodic.errors import (
    ConvergenceError,
    InvalidArgumentError,
    NotStabilizingError,
    NumericalError,
    PeriodicStudioError,
    SelfCheckError,
    UnstableSystemError,
)
from periodic.identification.subspace import identify
from periodic.simulation.continuous import forced_response_continuous, white_noise_response_continuous
from periodic.simulation.discrete import simulate, white_noise_response
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem, MechanicalSystem
from periodic.transforms.closed_loop import dynamic_output_feedback_loop, state_feedback_loop, static_output_feedback_loop
from periodic.transforms.discretize import sampled_noise_covariance, zoh_discretize
from periodic.transforms.lifting import cyclic_reformulation, from_statespace, frozen_statespace, lift

__all__ = [
    "ContinuousPeriodicSystem",
    "DiscretePeriodicSystem",
    "MechanicalSystem",
    "FloquetResult",
    "floquet",
    "h2_norm",
    "continuous_h2_norm",
    "h2_undefined_reason",
    "hinf_norm",
    "discrete_hinf_norm",
    "continuous_hinf_norm",
    "HinfNorm",
    "peak_gain",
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
