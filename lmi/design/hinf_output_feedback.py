r"""Certified periodic H-infinity dynamic output feedback by LMIs: solve, recover, back off, certify.

The LMIs are the periodic bounded-real lemma in the linearizing change of variables of
Scherer, Gahinet & Chilali 1997 (:func:`lmi.formulations.hinf_output_feedback.hinf_output_feedback_lmi`;
periodic lemma after Bittanti & Colaneri 2009, Ch. 9, cyclic unknowns as De Souza &
Trofino 2000), for the full-order periodic controller
:math:`\xi_{k+1} = A_{c,k}\xi_k + B_{c,k}y_k`, :math:`u_k = C_{c,k}\xi_k + D_{c,k}y_k`.

Recovery: as for H2 (:func:`lmi.design.output_feedback.recover_controller`, balanced
factors :math:`N_kM_k^T = I - Y_kX_k`), designed for :math:`D_{22} = 0` and transformed
to the plant's :math:`D_{22}` by the exact loop transformation
(:math:`T = I + D_cD_{22}`, the same as the H2 driver).  The closed loop w -> z of the
transformed controller with the plant equals that of the designed controller with
:math:`D_{22} = 0`, so every figure carries over.

Back-off.  At the optimum :math:`\gamma^\star` the LMI solution is a boundary point and the
factors can be badly conditioned; when the recovered controller fails its certificate or
its factor condition number exceeds ``max_condition``, the margin SDP
(:func:`lmi.formulations.hinf_output_feedback.hinf_output_feedback_backoff_sdp`) is solved
at :math:`\gamma \le (1 + \delta)\gamma^\star` (δ = ``backoff``, relative on
:math:`\gamma`, as :func:`lmi.design.hinf.hinf_state_feedback`), or at the fixed level
``gamma``, and that controller is certified instead.

**Certificate**, independent of the solver (a failed one raises, no result is returned):

* the closed loop (:func:`periodic.transforms.closed_loop.dynamic_output_feedback_loop`)
  is asymptotically stable: :func:`periodic.design.certificate.certify`, i.e. its Floquet
  multipliers by :func:`periodic.analysis.floquet.floquet` (periodic Schur), and its H2 norm;
* its H-infinity norm, :func:`periodic.analysis.hinf.hinf_norm` (a proved bracket): the
  upper end must not exceed the level the LMI claims by more than
  :data:`lmi.design.result.CERTIFICATE_RTOL` (relative);
* with ``max_multiplier = r``: the closed-loop spectral radius is :math:`\le r` (same
  tolerance);
* the factors of the recovery have condition number :math:`\le` ``max_condition``.

Results are :class:`lmi.design.hinf.HinfDesignResult` (``hinf`` a
:class:`~lmi.design.hinf.HinfCertificate`; ``to_dict`` has the ``pstudio design --json``
key ``hinf_closed_loop``).
"""

from __future__ import annotations

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.analysis.hinf import hinf_norm
from periodic.design.certificate import Certificate, certify
from periodic.errors import NumericalError, SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.transforms.closed_loop import dynamic_output_feedback_loop
from periodic.validation import nonnegative_number, positive_number

from lmi.backends.solvers import SDPSolution, check_solver
from lmi.design.hinf import _DISCRETE_MODEL, HinfCertificate, HinfDesignResult, _solve
from lmi.design.output_feedback import with_d22, recover_controller
from lmi.design.result import CERTIFICATE_RTOL
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.formulations.hinf import check_max_multiplier
from lmi.formulations.hinf_output_feedback import (
    HinfOutputFeedbackLMI,
    check_hinf_output_feedback_plant,
    hinf_output_feedback_backoff_sdp,
    hinf_output_feedback_lmi,
)

__all__ = ["hinf_output_feedback", "certify_hinf_output_feedback"]

def certify_hinf_output_feedback(
    plant: DiscretePeriodicSystem,
    controller: dict,
    *,
    gamma_bound: float,
    max_multiplier: float | None = None,
    solver: str = "clarabel",
) -> tuple[DiscretePeriodicSystem, Certificate, HinfCertificate]:
    r"""Certify a periodic dynamic controller against an LMI's H-infinity (and region) claim.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        The generalized plant (its :math:`D_{22}` included).
    controller : dict
        ``Ac, Bc, Cc, Dc`` of shapes (N, nc, nc), (N, nc, p), (N, m, nc), (N, m, p).
    gamma_bound : float
        The LMI's level :math:`\gamma`: the proved upper end of the closed-loop
        H-infinity bracket must be :math:`\le \gamma(1 + \text{rtol})`.
    max_multiplier : float, optional
        r: the closed-loop spectral radius must be :math:`\le r(1 + \text{rtol})`.
    solver : str
        Selects rtol = :data:`~lmi.design.result.CERTIFICATE_RTOL` ``[solver]``.

    Returns
    -------
    closed_loop : DiscretePeriodicSystem
        w -> z, state :math:`[x; \xi]`.
    certificate : Certificate
        Closed-loop multipliers and H2 norm.
    hinf : HinfCertificate
        The proved H-infinity bracket and its gap to ``gamma_bound``.

    Raises
    ------
    NotStabilizingError
        The closed loop is not asymptotically stable.
    SelfCheckError
        A certified figure contradicts the LMI's claim.
    """
    rtol = CERTIFICATE_RTOL[check_solver(solver)]
    gamma_bound = positive_number("gamma_bound", gamma_bound)
    closed = dynamic_output_feedback_loop(plant, **controller)
    cert = certify(closed)
    if max_multiplier is not None:
        r = check_max_multiplier(max_multiplier)
        rho = cert.spectral_radius  # periodic.analysis.floquet.floquet of the closed loop, inside certify
        if rho > r * (1 + rtol):
            raise SelfCheckError(f"closed-loop spectral radius {rho:.10g} exceeds max_multiplier {r:.10g}")
    hn = hinf_norm(closed)
    gap = (hn.upper - gamma_bound) / gamma_bound
    if not gap <= rtol:
        raise SelfCheckError(
            f"certified closed-loop H-infinity norm (proved upper bound {hn.upper:.10g}) exceeds the LMI's "
            f"gamma {gamma_bound:.10g} (relative excess {gap:.2e} > {rtol:g})"
        )
    hcert = HinfCertificate(
        float(hn.norm), float(hn.lower), float(hn.upper), float(hn.peak_frequency), float(gamma_bound),
        float(gap), _DISCRETE_MODEL,
        f"{hn.method}: proved bracket [lower, upper] of the closed loop (worst-case input, bounded-real certificate)",
    )
    return closed, cert, hcert


def hinf_output_feedback(
    plant,
    *,
    gamma: float | None = None,
    max_multiplier: float | None = None,
    solver: str = "clarabel",
    settings: dict | None = None,
    backoff: float = 1e-3,
    max_condition: float = 1e6,
    balance: bool = True,
    method: str = "hinf",
) -> HinfDesignResult:
    r"""Periodic H-infinity dynamic output feedback by the cyclic bounded-real LMIs, certified.

    Solves (:func:`lmi.formulations.hinf_output_feedback.hinf_output_feedback_lmi`)

    .. math::

        \min g\quad\text{s.t.}\quad
        \begin{bmatrix}\mathcal P_k & 0 & \mathcal A_k^T & \mathcal C_k^T\\
        \star & gI & \mathcal B_k^T & \mathcal D_k^T\\
        \star & \star & \mathcal P_{k^+} & 0\\ \star & \star & \star & I\end{bmatrix}\succeq 0,
        \quad k = 0..N-1,

    :math:`\gamma^\star = \sqrt{g^\star}` (with ``gamma`` given: feasibility at
    :math:`g = \gamma^2`), plus :math:`\begin{bmatrix}r^{2/N}\mathcal P_k & \mathcal A_k^T\\
    \star & \mathcal P_{k^+}\end{bmatrix}\succeq 0` when ``max_multiplier = r`` is given;
    recovers the full-order periodic controller, backs off when needed and certifies it
    (module docstring).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant (DESIGN.md partition) with ``ncon`` controls and ``nmeas``
        measurements; :math:`D_{22} \ne 0` is allowed.  No rank condition on
        :math:`D_{12}, D_{21}` is required (a singular problem's infimum is approached by
        ill-conditioned controllers, which the certificate rejects).
    gamma : float, optional
        H-infinity level to achieve; default: minimize.
    max_multiplier : float, optional
        Bound r on the closed-loop Floquet multipliers (per period, :math:`|\mu| \le r`).
    solver, settings
        See :mod:`lmi.backends.solvers`.
    backoff : float
        δ >= 0: when the controller recovered at the optimum fails its certificate or is
        ill conditioned, the margin SDP at :math:`\gamma \le (1 + \delta)\gamma^\star` is
        solved instead (``details["backed_off"]``).  0: raise.  (At a fixed ``gamma`` the
        margin SDP is solved at that level.)
    max_condition : float
        Largest accepted condition number of the recovery factors :math:`N_k, M_k`
        (square root of cond(:math:`I - Y_kX_k`)).
    balance : bool
        Solve in balanced state coordinates (:mod:`lmi.design.scaling`; the controller maps y
        to u, so it applies to the given plant unchanged).
    method : str
        Name recorded in the result.

    Returns
    -------
    HinfDesignResult
        ``controller`` holds ``Ac, Bc, Cc, Dc`` (for the plant's :math:`D_{22}`);
        ``objective`` None (no H2 claim); ``hinf`` the certified closed-loop bracket and the
        level certified against (``gamma_lmi``); ``details["lmi_gamma"]`` the LMI optimum
        :math:`\gamma^\star` (or the fixed level), ``details["gamma_certified_against"]``,
        ``details["factor_condition"]`` (and ``..._first_solve``), ``details["backed_off"]``;
        ``certificate`` the closed-loop multipliers and H2 norm.

    Raises
    ------
    InvalidArgumentError
        Bad plant, ``gamma``, ``max_multiplier``, ``backoff``, ``max_condition`` or solver.
    InfeasibleLMIError
        No stabilizing controller with H-infinity norm below ``gamma`` (multipliers
        inside r).
    InaccurateSolveError
        The solver stopped short (e.g. on the back-off SDP of a singular problem: a larger
        ``backoff`` helps).
    NotStabilizingError, SelfCheckError
        The certificate rejects the design.

    Notes
    -----
    Checked in ``tests/test_hinf_output_feedback.py`` against gamma-bisections on Riccati
    equations: the optimum is the discrete two-Riccati value (cyclic reformulation for
    periodic plants); with :math:`C_2 = I, D_{21} = 0` it is the state-feedback optimum; it
    is bounded below by the full-information optimum, and in discrete time it can be
    *below* the state-feedback one (:math:`u_k = D_{c,k}y_k` sees :math:`D_{21}w_k`).  For a
    time-invariant plant it does not depend on the period N it is embedded with
    (Khargonekar, Poolla & Tannenbaum 1985).  Continuous plants are not accepted; their
    sampled-data plant (:func:`lmi.design.sampled_data.sampled_data_plant`) can be designed,
    but its sampled measurements carry no noise (a singular problem, see ``backoff``).
    """
    check_solver(solver)
    p = check_hinf_output_feedback_plant(plant)
    if gamma is not None:
        gamma = positive_number("gamma", gamma)
    r = None if max_multiplier is None else check_max_multiplier(max_multiplier)
    backoff = nonnegative_number("backoff", backoff)
    max_condition = positive_number("max_condition", max_condition)
    d = balancing_scaling(p) if balance else np.ones(p.n_states)
    ps = scale_states(p, d)
    design_plant = DiscretePeriodicSystem(
        ps.A, ps.B, ps.C, np.block([[ps.D11, ps.D12], [ps.D21, np.zeros_like(ps.D22)]]), ncon=ps.ncon, nmeas=ps.nmeas
    )
    lmi = hinf_output_feedback_lmi(design_plant, gamma=gamma, max_multiplier=r)
    what = "no stabilizing periodic dynamic output feedback"
    what += f" with H-infinity norm below gamma = {gamma:g}" if gamma is not None else ""
    what += f" with closed-loop multipliers inside |mu| <= {r:g}" if r is not None else ""
    sol = _solve(lmi.sdp, solver, settings, what)
    g_opt = g = lmi.gamma(sol.values)
    cond_first = None
    retried = None
    try:
        controller, cond = _recover(design_plant, ps, lmi, sol)
        cond_first = cond
        _check_condition(cond, max_condition)
        closed, cert, hcert = certify_hinf_output_feedback(
            p, controller, gamma_bound=g, max_multiplier=r, solver=solver
        )
    except NumericalError as exc:
        if gamma is None and not backoff:
            raise
        g = g_opt if gamma is not None else g_opt * (1 + backoff)
        retried = f"{type(exc).__name__} at the first solution ({exc}); margin SDP solved at gamma <= {g:.10g}"
        sol = _back_off(lmi, sol, None if gamma is not None else g, solver, settings, what)
        controller, cond = _recover(design_plant, ps, lmi, sol)
        _check_condition(cond, max_condition)
        closed, cert, hcert = certify_hinf_output_feedback(
            p, controller, gamma_bound=g, max_multiplier=r, solver=solver
        )
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = {
        "lmi_gamma": g_opt,
        "gamma_certified_against": g,
        "gamma_fixed": gamma is not None,
        "max_multiplier": r,
        "backed_off": retried is not None,
        "backoff": retried,
        "factor_condition_first_solve": cond_first,
        "factor_condition": cond,
        "hinf_model": _DISCRETE_MODEL,
        "state_scaling": [float(x) for x in d],
    }
    return HinfDesignResult(
        method, controller, closed, float(h2_norm(p.performance_channel())), None, cert, report, details,
        formulation=lmi.sdp.name, reference=lmi.sdp.reference, hinf=hcert,
    )


def _recover(design_plant, scaled_plant, lmi: HinfOutputFeedbackLMI, sol) -> tuple[dict, float]:
    """The controller for the plant's D22 and the worse factor condition number."""
    try:
        controller, conds = recover_controller(design_plant, lmi, sol)
        controller = with_d22(scaled_plant, controller)
    except np.linalg.LinAlgError as exc:
        raise SelfCheckError(f"the controller cannot be recovered: I - Y X or I + Dc D22 is singular ({exc})") from None
    if not all(np.all(np.isfinite(v)) for v in controller.values()):
        raise SelfCheckError("the recovered controller has non-finite entries")
    return controller, float(np.sqrt(np.max(conds)))


def _check_condition(cond: float, max_condition: float) -> None:
    if not cond <= max_condition:
        raise SelfCheckError(
            f"the recovered controller is ill conditioned: factors of I - Y X with condition number {cond:.3g} "
            f"> max_condition = {max_condition:g} (raise backoff, or the level gamma)"
        )


def _back_off(lmi: HinfOutputFeedbackLMI, sol: SDPSolution, gamma_bound, solver, settings, meaning) -> SDPSolution:
    """The margin SDP at ``gamma_bound`` (or the fixed level), margin capped by the largest eigenvalue of X."""
    cap = max(float(np.max(np.linalg.eigvalsh(sol[x]))) for x in lmi.X)
    sdp, _ = hinf_output_feedback_backoff_sdp(lmi, max(cap, np.finfo(float).tiny), gamma_bound)
    return _solve(sdp, solver, settings, meaning)
