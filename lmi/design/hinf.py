r"""Certified periodic H-infinity, mixed H2/H-infinity and multiplier-region state feedback.

Drivers of the LMIs of :mod:`lmi.formulations.hinf` (``u = K x``, closed loop
:math:`A + B_2K`):

* :func:`hinf_state_feedback` -- minimize (or achieve) the closed-loop H-infinity norm by the
  periodic bounded-real lemma in :math:`(Q_k, Y_k = K_kQ_k, \gamma^2)`;
* :func:`mixed_h2_hinf_state_feedback` -- minimize the H2 bound subject to
  :math:`\|T_{zw}\|_\infty \le \gamma_{\max}`, one shared :math:`Q_k` (conservative);
* :func:`h2_state_feedback_in_region` -- the H2 dual LMIs (De Souza & Trofino 2000) with
  the closed-loop multipliers confined to :math:`|\mu| \le r`.

All accept ``max_multiplier = r``: every closed-loop Floquet multiplier (eigenvalue of
the closed-loop monodromy, per period -- the ``closed_loop.spectral_radius`` of the
studio) in :math:`|\mu| \le r` (:func:`lmi.formulations.hinf.multiplier_region_lmis`).

**Certificates**, independent of the solver (DESIGN.md: a design whose certificate
disagrees with the solver's objective beyond tolerance is an error):

* H-infinity: :func:`periodic.analysis.hinf.discrete_hinf_norm` of the closed loop, a
  *proved* bracket [lower, upper] (level-set method, periodic bounded-real certificate for
  the upper end); the upper end must not exceed the LMI's :math:`\gamma` by more than
  :data:`lmi.design.result.CERTIFICATE_RTOL` (relative), else
  :class:`~periodic.errors.SelfCheckError`;
* H2: the closed-loop periodic Lyapunov equations
  (:func:`periodic.design.certificate.certify`); an LMI H2 bound must not be exceeded
  (beyond the same tolerance);
* multipliers: :func:`periodic.analysis.floquet.floquet` of the closed loop (periodic
  Schur); with ``max_multiplier`` the spectral radius must be :math:`\le r` (same
  tolerance).

**Continuous plants** are designed on their sampled-data plant
(:func:`lmi.design.sampled_data.sampled_data_plant`, ``steps`` samples per period, zero-order
hold).  Its H2 norm is the continuous (mean) H2 norm of the sampled-data loop; its
H-infinity norm is that of the *discrete design model* -- disturbances entering once per
sample through the intersample covariance factors, performance output scaled by
:math:`1/\sqrt T` -- not the L2 gain of the continuous loop (``details["hinf_model"]``
says so).

The H-infinity results are :class:`HinfDesignResult` (an
:class:`~lmi.design.result.LMIDesignResult` with ``hinf``, a :class:`HinfCertificate`);
its ``to_dict`` adds the ``pstudio design --json`` key ``hinf_closed_loop``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.analysis.hinf import HinfNorm, discrete_hinf_norm
from periodic.design.certificate import Certificate, certify
from periodic.errors import InvalidArgumentError, NotStabilizingError, SelfCheckError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.validation import positive_number
from periodic.transforms.closed_loop import state_feedback_loop

from lmi.backends.solvers import SDPSolution, check_solver, solve_sdp
from lmi.design.result import CERTIFICATE_RTOL, LMIDesignResult
from lmi.design.sampled_data import sampled_data_plant
from lmi.design.scaling import balancing_and_signal_scaling, scale_signals, scale_states
from lmi.errors import InfeasibleLMIError
from lmi.formulations.hinf import (
    check_max_multiplier,
    hinf_state_feedback_lmi,
    mixed_h2_hinf_lmi,
    multiplier_region_lmis,
)
from lmi.formulations.state_feedback import check_synthesis_plant, state_feedback_dual_lmi
from lmi.problem import SDP

__all__ = [
    "HinfCertificate",
    "HinfDesignResult",
    "hinf_state_feedback",
    "mixed_h2_hinf_state_feedback",
    "h2_state_feedback_in_region",
    "certify_state_feedback",
    "DEFAULT_STEPS",
]

#: Samples per period of a continuous plant (as the H2 LMI methods of the command line).
DEFAULT_STEPS = 28

_DISCRETE_MODEL = "the discrete plant as given (l2 gain w -> z, = H-infinity norm of the lifted system)"
_SAMPLED_MODEL = (
    "the discrete sampled-data design model (sampled_data_plant, {steps} samples per period): disturbances "
    "enter once per sample through the intersample covariance factors, z carries the 1/sqrt(T) scaling of the "
    "mean H2 convention; it is not the L2 gain of the continuous loop"
)


@dataclass(frozen=True)
class HinfCertificate:
    """The closed-loop H-infinity norm, certified independently of the solver.

    Attributes
    ----------
    norm, lower, upper : float
        :func:`periodic.analysis.hinf.discrete_hinf_norm` of the closed loop: the attained
        peak and the proved bracket.
    peak_frequency : float
        Lifted frequency of the worst-case input (rad per period, in [0, pi]).
    gamma_lmi : float or None
        The level the LMI guarantees (its optimal or fixed :math:`\\gamma`, or
        :math:`\\gamma_{\\max}`).
    gap : float or None
        ``(upper - gamma_lmi) / gamma_lmi`` (<= tolerance, else the design raised).
    model : str
        Which system the norm is of.
    method : str
    """

    norm: float
    lower: float
    upper: float
    peak_frequency: float
    gamma_lmi: float | None
    gap: float | None
    model: str
    method: str

    def to_dict(self) -> dict:
        return {
            "norm": self.norm,
            "lower": self.lower,
            "upper": self.upper,
            "peak_frequency": self.peak_frequency,
            "gamma_lmi": self.gamma_lmi,
            "gap": self.gap,
            "model": self.model,
            "method": self.method,
        }


@dataclass(frozen=True)
class HinfDesignResult(LMIDesignResult):
    """An :class:`~lmi.design.result.LMIDesignResult` with the certified H-infinity norm.

    Attributes
    ----------
    hinf : HinfCertificate or None
    """

    hinf: HinfCertificate | None = None

    @property
    def hinf_closed_loop(self) -> float:
        """The certified closed-loop H-infinity norm (the attained peak; ``hinf.upper`` is proved)."""
        return float("nan") if self.hinf is None else self.hinf.norm

    def to_dict(self) -> dict:
        """:meth:`LMIDesignResult.to_dict` plus ``hinf_closed_loop`` (:meth:`HinfCertificate.to_dict`)."""
        out = super().to_dict()
        out["hinf_closed_loop"] = None if self.hinf is None else self.hinf.to_dict()
        return out


def _design_plant(plant, steps):
    """(discrete design plant, model description, sampled-data details or None)."""
    if isinstance(plant, ContinuousPeriodicSystem):
        N = DEFAULT_STEPS if steps is None else steps
        d = sampled_data_plant(plant, N)
        return d, _SAMPLED_MODEL.format(steps=N), {"steps": N, "sample_time": plant.period / N}
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a periodic system, got {type(plant).__name__}")
    if steps is not None:
        raise InvalidArgumentError("steps", "applies only to continuous plants (samples per period)")
    return plant, _DISCRETE_MODEL, None


def certify_state_feedback(
    plant,
    K,
    *,
    solver: str = "clarabel",
    gamma_bound: float | None = None,
    h2_bound: float | None = None,
    max_multiplier: float | None = None,
    model: str = _DISCRETE_MODEL,
) -> tuple[object, Certificate, HinfCertificate]:
    r"""Certify ``u = K x`` on a discrete plant against an LMI's H-infinity / H2 / region claims.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
    K : ndarray, shape (N, m, n)
    solver : str
        Selects the tolerance :data:`~lmi.design.result.CERTIFICATE_RTOL`.
    gamma_bound : float, optional
        The LMI's H-infinity level: the proved upper end of the closed-loop bracket must be
        :math:`\le \gamma(1 + \text{rtol})`.
    h2_bound : float, optional
        The LMI's H2 upper bound: the certified H2 norm must be :math:`\le` it
        :math:`(1 + \text{rtol})`.
    max_multiplier : float, optional
        r: the closed-loop spectral radius must be :math:`\le r(1 + \text{rtol})`.

    Returns
    -------
    closed_loop, Certificate, HinfCertificate

    Raises
    ------
    NotStabilizingError
        Unstable closed loop.
    SelfCheckError
        A certified figure contradicts the LMI's claim.
    """
    rtol = CERTIFICATE_RTOL[check_solver(solver)]
    closed = state_feedback_loop(plant, K)
    cert = certify(closed, None)
    if h2_bound is not None:
        if cert.h2 > h2_bound * (1 + rtol) + 1e-14:
            raise SelfCheckError(
                f"certified closed-loop H2 norm {cert.h2:.10g} exceeds the LMI bound {h2_bound:.10g} "
                f"(relative excess {(cert.h2 - h2_bound) / h2_bound:.2e} > {rtol:g})"
            )
        gap = (h2_bound - cert.h2) / max(cert.h2, np.finfo(float).tiny)
        cert = dataclasses.replace(cert, objective_gap=float(gap))
    if max_multiplier is not None:
        r = check_max_multiplier(max_multiplier)
        if cert.spectral_radius > r * (1 + rtol):
            raise SelfCheckError(
                f"closed-loop spectral radius {cert.spectral_radius:.10g} exceeds max_multiplier {r:.10g}"
            )
    hn: HinfNorm = discrete_hinf_norm(closed)
    gap = None
    if gamma_bound is not None:
        gap = (hn.upper - gamma_bound) / gamma_bound
        if gap > rtol:
            raise SelfCheckError(
                f"certified closed-loop H-infinity norm (proved upper bound {hn.upper:.10g}) exceeds the LMI's "
                f"gamma {gamma_bound:.10g} (relative excess {gap:.2e} > {rtol:g})"
            )
    hcert = HinfCertificate(
        float(hn.norm), float(hn.lower), float(hn.upper), float(hn.peak_frequency),
        None if gamma_bound is None else float(gamma_bound), None if gap is None else float(gap), model,
        f"{hn.method}: proved bracket [lower, upper] of the closed loop (worst-case input, bounded-real certificate)",
    )
    return closed, cert, hcert


def _gains(Q, Y, sol: SDPSolution, d: np.ndarray, s: float) -> tuple[np.ndarray, np.ndarray]:
    """:math:`K_k = Y_kQ_k^{-1}` mapped back from the balanced coordinates and the disturbance
    scaling s (:math:`Q \to s^2Q`, K unchanged), and the :math:`Q_k`."""
    Ks = np.stack([np.linalg.solve(sol[q], sol[y].T).T for q, y in zip(Q, Y)])
    Qs = np.stack([sol[q] for q in Q]) / s**2
    return Ks / d[None, None, :], Qs * d[None, :, None] * d[None, None, :]


def _solve(sdp: SDP, solver: str, settings, meaning: str) -> SDPSolution:
    try:
        return solve_sdp(sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained(meaning) from None


def _prepare(plant, steps, solver, balance):
    """The design plant, its model description, and the plant the LMIs are posed on.

    With ``balance``: balanced state coordinates d, disturbances scaled by s and performance
    outputs by c (:func:`lmi.design.scaling.balancing_and_signal_scaling`), so that the
    gramians are of unit size and the solver's absolute tolerances are relative ones.  The
    gains do not change; both norms of the posed problem are ``unit = s c`` times those of
    the plant, and every level given or reported is mapped by it.  (Without the signal
    scaling, the mixed design of the rotor blade sampled at N = 4 fails in Clarabel for
    every bound tried.)
    """
    check_solver(solver)
    d_plant, model, sampled = _design_plant(plant, steps)
    check_synthesis_plant(d_plant)
    d, s, c = balancing_and_signal_scaling(d_plant) if balance else (np.ones(d_plant.n_states), 1.0, 1.0)
    return d_plant, model, sampled, (d, s, s * c), scale_signals(scale_states(d_plant, d), s, c)


def _details(base: dict, model: str, sampled, scaling) -> dict:
    d, s, unit = scaling
    out = dict(base)
    out["hinf_model"] = model
    out["state_scaling"] = [float(x) for x in d]
    out["signal_scaling"] = {"disturbance": s, "performance": unit / s}
    if sampled is not None:
        out["sampled_data_model"] = sampled
    return out


def hinf_state_feedback(
    plant,
    *,
    gamma: float | None = None,
    max_multiplier: float | None = None,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
    steps: int | None = None,
    backoff: float = 1e-3,
    method: str = "hinf",
) -> HinfDesignResult:
    r"""Periodic H-infinity state feedback ``u = K x`` by the cyclic bounded-real LMIs, certified.

    Solves (:func:`lmi.formulations.hinf.hinf_state_feedback_lmi`)

    .. math::

        \min_{Q_k, Y_k, g} g\quad\text{s.t.}\quad
        \begin{bmatrix} Q_{k^+} & A_kQ_k + B_{2k}Y_k & B_{1k} & 0\\
        \star & Q_k & 0 & (C_{1k}Q_k + D_{12k}Y_k)^T\\
        \star & \star & I & D_{11k}^T\\ \star & \star & \star & gI\end{bmatrix}\succeq 0,

    :math:`\gamma = \sqrt g`, :math:`K_k = Y_kQ_k^{-1}` (with ``gamma`` given: the
    feasibility problem at :math:`g = \gamma^2`, whose central solution is better
    conditioned than the optimum), plus the multiplier-region LMIs when ``max_multiplier``
    is given.

    Parameters
    ----------
    plant : DiscretePeriodicSystem or ContinuousPeriodicSystem
        Generalized plant (``ncon`` controls, :math:`D_{12}` of full column rank).  A
        continuous plant is designed on ``sampled_data_plant(plant, steps)``.
    gamma : float, optional
        H-infinity level to achieve; default: minimize.
    max_multiplier : float, optional
        Bound r on the closed-loop Floquet multipliers (per period, :math:`|\mu| \le r`).
    solver : str
        See :mod:`lmi.backends.solvers`.
    settings : dict, optional
    balance : bool
        Solve in balanced state coordinates (:mod:`lmi.design.scaling`).
    steps : int, optional
        Samples per period for a continuous plant (default :data:`DEFAULT_STEPS`).
    backoff : float
        When minimizing: if the gain recovered at the optimum :math:`\gamma^\star` (a
        boundary point, where :math:`Y_kQ_k^{-1}` may be inaccurate) fails its certificate,
        the feasibility problem at :math:`(1 + \text{backoff})\gamma^\star` is solved and its
        central solution certified instead (``details["backoff"]`` says so).  0: raise.
    method : str
        Name recorded in the result.

    Returns
    -------
    HinfDesignResult
        ``controller["K"]`` (N, m, n) and ``controller["Q"]``; ``objective`` None (no H2
        claim); ``hinf`` the certified closed-loop H-infinity bracket and the level it was
        certified against (``gamma_lmi``); ``details["lmi_gamma"]`` the LMI optimum
        :math:`\gamma^\star` (or the fixed ``gamma``); ``certificate`` the closed-loop
        multipliers and H2 norm.

    Raises
    ------
    InvalidArgumentError
        Bad plant, ``gamma``, ``max_multiplier``, ``steps`` or solver.
    InfeasibleLMIError
        No stabilizing gain with H-infinity norm below ``gamma`` (multipliers inside r).
    NotStabilizingError, SelfCheckError
        The certificate rejects the design.
    """
    d_plant, model, sampled, scaling, scaled = _prepare(plant, steps, solver, balance)
    d, s, unit = scaling
    if gamma is not None:
        gamma = positive_number("gamma", gamma)
    if max_multiplier is not None:
        max_multiplier = check_max_multiplier(max_multiplier)
    lmi = hinf_state_feedback_lmi(scaled, gamma=None if gamma is None else gamma * unit, max_multiplier=max_multiplier)
    what = "no stabilizing periodic state feedback"
    what += f" with H-infinity norm below gamma = {float(gamma):g}" if gamma is not None else ""
    what += f" with closed-loop multipliers inside |mu| <= {max_multiplier:g}" if max_multiplier is not None else ""
    sol = _solve(lmi.sdp, solver, settings, what)
    g_opt = g = lmi.gamma(sol.values) / unit
    K, Q = _gains(lmi.Q, lmi.Y, sol, d, s)
    retried = None
    try:
        closed, cert, hcert = certify_state_feedback(
            d_plant, K, solver=solver, gamma_bound=g, max_multiplier=max_multiplier, model=model
        )
    except (SelfCheckError, NotStabilizingError) as exc:
        if gamma is not None or not backoff:
            raise
        # the optimum is a boundary point whose gain Y Q^{-1} can be inaccurate: take the
        # central solution of the feasibility problem slightly above it, and certify that
        retried = f"{type(exc).__name__} at the optimum ({exc}); re-solved at gamma = (1 + {backoff:g}) x optimum"
        g = g_opt * (1 + backoff)
        lmi = hinf_state_feedback_lmi(scaled, gamma=g * unit, max_multiplier=max_multiplier)
        sol = _solve(lmi.sdp, solver, settings, what)
        K, Q = _gains(lmi.Q, lmi.Y, sol, d, s)
        closed, cert, hcert = certify_state_feedback(
            d_plant, K, solver=solver, gamma_bound=g, max_multiplier=max_multiplier, model=model
        )
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = _details({"lmi_gamma": g_opt, "gamma_certified_against": g, "gamma_fixed": gamma is not None,
                        "max_multiplier": max_multiplier, "backoff": retried}, model, sampled, scaling)
    return HinfDesignResult(
        method, {"K": K, "Q": Q}, closed, float(h2_norm(d_plant.performance_channel())), None, cert, report,
        details, formulation=lmi.sdp.name, reference=lmi.sdp.reference, hinf=hcert,
    )


def mixed_h2_hinf_state_feedback(
    plant,
    gamma_max: float,
    *,
    max_multiplier: float | None = None,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
    steps: int | None = None,
    method: str = "h2-hinf",
) -> HinfDesignResult:
    r"""Mixed H2/H-infinity state feedback: min H2 bound s.t. :math:`\|T_{zw}\|_\infty \le \gamma_{\max}`.

    Solves :func:`lmi.formulations.hinf.mixed_h2_hinf_lmi`,

    .. math::

        \min\sum_k\operatorname{tr}W_k + \sum_k\|D_{11k}\|_F^2\ \text{s.t.}\
        \begin{bmatrix}Q_{k^+} - B_{1k}B_{1k}^T & A_kQ_k + B_{2k}Y_k\\ \star & Q_k\end{bmatrix}
        \succeq 0,\
        \begin{bmatrix}W_k & \tilde C_{1k}Q_k + \tilde D_{12k}Y_k\\ \star & Q_k\end{bmatrix}
        \succeq 0,\
        \mathcal H_k(Q, Y, \gamma_{\max}^2) \succeq 0,

    with one :math:`Q_k` for both norms -- the usual conservative "same Lyapunov matrix"
    mixed design (Khargonekar & Rotea 1991; Scherer, Gahinet & Chilali 1997).  Both norms
    are certified: the closed-loop H2 norm (periodic Lyapunov) is at most the LMI bound
    (``objective``) and the proved H-infinity upper bound at most :math:`\gamma_{\max}`.

    Parameters
    ----------
    plant : DiscretePeriodicSystem or ContinuousPeriodicSystem
    gamma_max : float
        H-infinity bound; must exceed the optimum of :func:`hinf_state_feedback`.
    max_multiplier, solver, settings, balance, steps, method
        As in :func:`hinf_state_feedback`.

    Returns
    -------
    HinfDesignResult
        ``objective`` = the H2 bound (sum convention; for a continuous plant the mean H2
        norm of the sampled-data loop), ``certificate.h2`` the certified H2 norm,
        ``hinf`` the certified H-infinity bracket with ``gamma_lmi = gamma_max``.

    Raises
    ------
    InvalidArgumentError
        Bad ``gamma_max`` (names ``gamma_max``), plant, ``max_multiplier``, solver.
    InfeasibleLMIError
        ``gamma_max`` at or below the achievable H-infinity level (with the region).
    NotStabilizingError, SelfCheckError
        The certificate rejects the design.
    """
    d_plant, model, sampled, scaling, scaled = _prepare(plant, steps, solver, balance)
    d, s, unit = scaling
    gamma_max = positive_number("gamma_max", gamma_max)
    if max_multiplier is not None:
        max_multiplier = check_max_multiplier(max_multiplier)
    lmi = mixed_h2_hinf_lmi(scaled, gamma_max * unit, max_multiplier=max_multiplier)
    sol = _solve(lmi.sdp, solver, settings,
                 f"no stabilizing periodic state feedback with H-infinity norm below gamma_max = {gamma_max:g}"
                 " (with one shared Lyapunov matrix)")
    bound = lmi.h2_bound(sol.objective) / unit
    K, Q = _gains(lmi.Q, lmi.Y, sol, d, s)
    closed, cert, hcert = certify_state_feedback(
        d_plant, K, solver=solver, gamma_bound=gamma_max, h2_bound=bound, max_multiplier=max_multiplier,
        model=model,
    )
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = _details(
        {"lmi_h2": bound, "lmi_bound": "upper", "certified_h2": cert.h2, "gamma_max": gamma_max,
         "max_multiplier": max_multiplier,
         "conservatism": "one Lyapunov matrix Q_k shared by the H2 and H-infinity LMIs (Khargonekar & Rotea 1991)"},
        model, sampled, scaling,
    )
    return HinfDesignResult(
        method, {"K": K, "Q": Q}, closed, float(h2_norm(d_plant.performance_channel())), bound, cert, report,
        details, formulation=lmi.sdp.name, reference=lmi.sdp.reference, hinf=hcert,
    )


def h2_state_feedback_in_region(
    plant,
    max_multiplier: float,
    *,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
    steps: int | None = None,
    method: str = "lmi",
) -> HinfDesignResult:
    r"""H2 state feedback with the closed-loop multipliers in :math:`|\mu| \le r`, certified.

    The cyclic H2 LMIs of :func:`lmi.formulations.state_feedback.state_feedback_dual_lmi`
    (De Souza & Trofino 2000) in :math:`(X_k, Y_k = K_kX_k, W_k)`, plus
    :func:`lmi.formulations.hinf.multiplier_region_lmis` on the same :math:`(X_k, Y_k)`:
    :math:`\begin{bmatrix}r^{2/N}X_{k^+} & A_kX_k + B_{2k}Y_k\\ \star & X_k\end{bmatrix}\succeq 0`.
    The H2 value is then an upper bound (not the exact constrained optimum: one Lyapunov
    matrix for both specifications); the certified H2 norm must not exceed it and the
    certified spectral radius must not exceed r.  The closed-loop H-infinity norm is
    reported too (``hinf``, no LMI claim).

    Parameters
    ----------
    plant : DiscretePeriodicSystem or ContinuousPeriodicSystem
    max_multiplier : float
        r > 0.
    solver, settings, balance, steps, method
        As in :func:`hinf_state_feedback`.

    Returns
    -------
    HinfDesignResult
        ``objective`` the H2 bound, ``certificate`` the closed-loop figures.
    """
    d_plant, model, sampled, scaling, scaled = _prepare(plant, steps, solver, balance)
    d, s, unit = scaling
    r = check_max_multiplier(max_multiplier)
    base = state_feedback_dual_lmi(scaled)
    region = multiplier_region_lmis(scaled.A, scaled.B2, base.X, base.Y, r)
    name = base.sdp.name + f", multipliers |mu| <= {r:g}"
    sdp = SDP(name, base.sdp.objective, base.sdp.lmis + region, reference=base.sdp.reference)
    sol = _solve(sdp, solver, settings, f"no stabilizing periodic state feedback with multipliers inside |mu| <= {r:g}")
    bound = math.sqrt(max(sol.objective, 0.0)) / unit
    K, X = _gains(base.X, base.Y, sol, d, s)
    closed, cert, hcert = certify_state_feedback(
        d_plant, K, solver=solver, h2_bound=bound, max_multiplier=r, model=model
    )
    report = sol.report()
    report["formulation"] = name
    details = _details({"lmi_h2": bound, "lmi_bound": "upper", "certified_h2": cert.h2, "max_multiplier": r},
                       model, sampled, scaling)
    return HinfDesignResult(
        method, {"K": K, "X": X}, closed, float(h2_norm(d_plant.performance_channel())), bound, cert, report,
        details, formulation=name, reference=sdp.reference, hinf=hcert,
    )
