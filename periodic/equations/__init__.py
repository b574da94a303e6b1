"""Periodic matrix equations: Lyapunov and Riccati, discrete and continuous.

* :mod:`periodic.equations.discrete_lyapunov` -- forward/reverse discrete periodic Lyapunov;
* :mod:`periodic.equations.continuous_lyapunov` -- periodic Lyapunov differential equations;
* :mod:`periodic.equations.discrete_riccati` -- stabilizing periodic Riccati difference equation;
* :mod:`periodic.equations.continuous_riccati` -- periodic Riccati differential equation.

Every solver validates its arguments, solves, checks its residual and raises on failure.
Imports the kernels (:mod:`periodic.linalg`) and the system types only.
"""
