r"""The exact convex step of (multi-model) static output feedback, without an SDP solver.

The step of :mod:`lmi.formulations.static_output_feedback` (the convex inner approximation of
Dinh et al. 2012 applied to the cone-complementarity blocks of Oustry & Ait Rami 1997) is,
per model and with :math:`k^+ = k + 1 \bmod N`, at the linearization point
:math:`\bar P_k \succ 0` and with the loop matrices :math:`A_{cl}, B_{cl}, C_{cl}, D_{cl}`
affine in the gain :math:`\bar F`:

.. math::

    \mathcal O_k = \begin{bmatrix}P_k & A_{cl,k}^T\bar P_{k^+} & C_{cl,k}^T\\
    \star & \tilde Q_{k^+} & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\quad
    \mathcal C_k = \begin{bmatrix}W_k & B_{cl,k}^T\bar P_{k^+} & D_{cl,k}^T\\
    \star & \tilde Q_{k^+} & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\quad
    \mathcal T_k = 2\bar P_k - P_k - \tilde Q_k \succeq 0,

minimizing :math:`\gamma \ge \sum_k\operatorname{tr}W^{(i)}_k` over the models i.  These are
exactly the blocks ``observability``, ``cost`` and ``tangent`` that
:func:`lmi.formulations.static_output_feedback.model_lmis` builds; this module assembles the
same blocks (by calling that builder) to check its certificates.

**The reduction** (``shared/notes/lmi-structure.md``).  Fix :math:`\bar F`.

1. :math:`\tilde Q` can be set to :math:`2\bar P - P`.  By Schur complements
   (:math:`\tilde Q \succ 0`), :math:`\mathcal O_k \succeq 0` iff
   :math:`P_k \succeq A_{cl}^T\bar P_{k^+}\tilde Q_{k^+}^{-1}\bar P_{k^+}A_{cl} + C_{cl}^TC_{cl}`
   and :math:`\mathcal C_k \succeq 0` iff
   :math:`W_k \succeq B_{cl}^T\bar P_{k^+}\tilde Q_{k^+}^{-1}\bar P_{k^+}B_{cl} + D_{cl}^TD_{cl}`;
   both right-hand sides decrease as :math:`\tilde Q` grows, and :math:`\mathcal T` bounds
   :math:`\tilde Q \preceq 2\bar P - P`, so the largest choice loses nothing.  With
   :math:`\varphi_k(P) = \bar P_k(2\bar P_k - P)^{-1}\bar P_k` the step is

   .. math::

       P_k \succeq G_k(P_{k^+}) = A_{cl,k}^T\varphi_{k^+}(P_{k^+})A_{cl,k} + C_{cl,k}^TC_{cl,k},\qquad
       W_k \succeq B_{cl,k}^T\varphi_{k^+}(P_{k^+})B_{cl,k} + D_{cl,k}^TD_{cl,k},

   on :math:`2\bar P - P \succ 0`.
2. :math:`\varphi` is monotone and matrix convex (the inverse is), so G is: any feasible P
   dominates the limit of :math:`P^{j+1} = G(P^j)` from :math:`P^0 = 0` (induction:
   :math:`P^j \preceq P \Rightarrow G(P^j) \preceq G(P) \preceq P`), which is the **smallest
   periodic fixed point** :math:`P^\star`.  Since the W-bound is monotone in P, :math:`P^\star`
   minimizes every :math:`W_k` at once: the step's value for this gain is
   :math:`v(\bar F) = \sum_k\operatorname{tr}\big(B_{cl,k}^T\varphi_{k^+}(P^\star_{k^+})B_{cl,k}
   + D_{cl,k}^TD_{cl,k}\big)`, and v is convex in :math:`\bar F` (a partial minimization
   of a jointly convex problem).  The exact step is
   :math:`\min_{\bar F}\max_i v_i(\bar F)`, a small convex problem (for Bo105's constant
   1x6 gain, six unknowns).
3. The derivative of G at P is :math:`X \mapsto M_k^TX_{k^+}M_k` with
   :math:`M_k = (2\bar P_{k^+} - P_{k^+})^{-1}\bar P_{k^+}A_{cl,k}`.  A fixed point with
   :math:`\rho(M_{N-1}\cdots M_0) < 1` is the smallest one (by convexity
   :math:`\hat P - P^\star \preceq G'(\hat P)[\hat P - P^\star]`, and a positive contraction
   leaves only 0).  It is computed by **Newton's method from below**: start at the
   closed-loop observability gramian (a lower bound, since :math:`\varphi(P) \succeq P` by the
   tangent inequality of the inverse), and solve
   :math:`P^{j+1}_k = M_k^TP^{j+1}_{k^+}M_k + G_k(P^j) - M_k^TP^j_{k^+}M_k` (one periodic
   Lyapunov equation by the generator method of
   :mod:`periodic.equations.discrete_lyapunov`, with M at :math:`P^j`).  By convexity the iterates increase and stay below
   :math:`P^\star` (the convergence argument of monotone Newton for convex operators), so
   :math:`2\bar P - P^j \succ 0` throughout and the convergence is quadratic.  A gain with
   no such fixed point (Cholesky failure of :math:`2\bar P - P^j`, no convergence, or no
   periodic Lyapunov certificate :math:`Z_k = M_k^TZ_{k^+}M_k + I \succ 0` of the
   contraction at the end) is outside the step's domain: :math:`v = \infty`.  The checks at
   the end certify the smallest fixed point whatever the start.
4. The gradient by one adjoint (forward) periodic Lyapunov equation
   :math:`Y_{k^+} = M_kY_kM_k^T + S_{k^+}^TB_{cl,k}B_{cl,k}^TS_{k^+}`,
   :math:`S = \bar P(2\bar P - P^\star)^{-1}`, then, with
   :math:`\Phi_k = \varphi_{k^+}(P^\star_{k^+})`,

   .. math::

       \frac{\partial v}{\partial\bar F_k} = 2B_{2,k}^T\Phi_k(A_{cl,k}Y_kC_{2,k}^T + B_{cl,k}D_{21,k}^T)
       + 2D_{12,k}^T(C_{cl,k}Y_kC_{2,k}^T + D_{cl,k}D_{21,k}^T)

   (summed over k for a constant gain) -- the gradient of Varga & Pieters 1998 with the
   gramians replaced by :math:`\Phi` and Y.

**The outer problem** :math:`\min_{\bar F}\max_i v_i` is solved by a barrier method on its
epigraph and on the models' domains: for a barrier weight :math:`\mu`,
:math:`\psi_\mu(\bar F) = \min_t[t - \mu\sum_i\log(t - v_i(\bar F))] + \mu\sum_i\log b_i(\bar F)`
(t by a scalar Newton solve), with the margin :math:`b = \sum_k\operatorname{tr}Z_k`,
:math:`Z_k = M_k^TZ_{k^+}M_k + I`, which is smooth and infinite on the edge of a model's
domain (needed: a model's v can stay finite there, and the optimum then lies on that
model's edge -- where Clarabel, too, returns "almost solved" points slightly outside).  The
gradient of the first part is :math:`\sum_i\lambda_i\nabla v_i`, weights
:math:`\lambda_i = \mu/(t - v_i)` summing to one; the gradient of b takes two more adjoint
Lyapunov solves.  The Hessian is assembled from the exact rank-one barrier terms and
quasi-Newton (BFGS, started from finite differences of the gradients) models of every
:math:`\nabla^2v_i` and :math:`\nabla^2\log b_i`.  Each centering is a damped Newton
iteration with backtracking, also when a trial gain leaves a model's domain
(:math:`v_i = \infty`); then :math:`\mu` shrinks twentyfold until :math:`2V\mu` (V models)
is below ``rtol`` times the value.  The value returned is :math:`\max_iv_i` at the gain
returned -- certified, so an upper bound on the step's optimum (measured within 2e-9 of
Clarabel's optimum at tight tolerances, ``benchmarks/lmi_sof.py``).

**Certificates.**  For the gain returned every model carries
:math:`(P^\star, \tilde Q = 2\bar P - P^\star, W^\star)`; :func:`step_certificate` assembles
the three LMI families of the formulation at these values and checks the smallest
eigenvalue of every block relative to the block's norm.  At the fixed point
:math:`\mathcal O_k` and :math:`\mathcal T_k` are singular (the bounds are tight), so
"holds" means a relative smallest eigenvalue above :math:`-` :data:`LMI_TOL` (rounding).
The linearization points must be numerically positive definite (a gramian regularized as in
:func:`lmi.design.static_output_feedback.linearization_point` can fail this on plants with
nearly unobservable states; the check then names ``Pbars``).

Cost per evaluation of :math:`v_i` with its gradient: about ten periodic Lyapunov (Stein)
solves by the generator method, :math:`O(Nn^3)` time and :math:`O(Nn^2)` memory -- against an
SDP whose interior-point KKT system holds a dense block of order :math:`t(2n + p_z)` per PSD
cone (tens of GB for the 42/44-state Bo105 plants at N = 28).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import ConvergenceError, InvalidArgumentError, NumericalError, SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.validation import boolean, positive_integer, positive_number

from lmi.formulations.static_output_feedback import check_sof_models, gain_variables, model_lmis

__all__ = [
    "StepEvaluation",
    "StepCertificate",
    "ExactSOFStep",
    "step_value",
    "step_certificate",
    "exact_sof_step",
    "closed_loop_matrices",
    "LMI_TOL",
]

REFERENCE = "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012; El Ghaoui, Oustry & Ait Rami, IEEE TAC 42(8), 1997"

#: Largest accepted -(smallest eigenvalue) / (block norm) of a certificate's LMI block.
LMI_TOL = 1e-9

#: Newton's method for the fixed point: relative residual reached, the residual at which a
#: stagnating iteration (less than 10 % decrease) is accepted, and most iterations.
_NEWTON_TOL = 1e-14
_NEWTON_STALL = 1e-10
_NEWTON_MAX_ITER = 60

#: Largest relative residual accepted from a periodic Stein solve.
_STEIN_TOL = 1e-8


def _tr(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + _tr(M))


def _stein_forward(A: np.ndarray, G: np.ndarray) -> np.ndarray:
    r"""The forward periodic Lyapunov (Stein) equation :math:`S_{k+1} = A_kS_kA_k^T + G_k`, residual-checked.

    The generator method of :func:`periodic.equations.discrete_lyapunov.periodic_lyapunov_forward`
    (Varga & Pieters 1998) without its reciprocal-multiplier screening (``screen=False``):
    here every solve is inside the step's domain (a contracting M), the fixed point's
    contraction is certified separately (:func:`step_value`), and the screening's periodic
    pencil reduction costs seconds per call at Bo105 size.
    """
    return periodic_lyapunov_forward(A, _sym(G), method="generator", tol=_STEIN_TOL, screen=False)


def _stein_reverse(A: np.ndarray, Q: np.ndarray) -> np.ndarray:
    r""":math:`P_k = A_k^TP_{k+1}A_k + Q_k` (:func:`periodic_lyapunov_reverse`, as :func:`_stein_forward`)."""
    return periodic_lyapunov_reverse(A, _sym(Q), method="generator", tol=_STEIN_TOL, screen=False)


def _contraction_bound(M: np.ndarray) -> tuple[float, np.ndarray] | None:
    r"""A certified bound on :math:`\rho(M_{N-1}\cdots M_0)` below 1 and its certificate Z, or None.

    :math:`Z_k = M_k^TZ_{k+1}M_k + I` with every :math:`Z_k \succ 0` is a periodic Lyapunov
    certificate: :math:`M_k^TZ_{k+1}M_k = Z_k - I \preceq (1 - 1/\lambda_{max}(Z_k))Z_k`, so
    :math:`\rho^2 \le \prod_k(1 - 1/\lambda_{max}(Z_k))`.
    """
    n = M.shape[1]
    try:
        Z = _stein_reverse(M, np.broadcast_to(np.eye(n), M.shape).copy())
        lmin = np.linalg.eigvalsh(Z)
    except (NumericalError, np.linalg.LinAlgError):
        return None
    if not np.all(lmin[:, 0] > 0.0):
        return None
    return float(np.sqrt(np.prod(1.0 - 1.0 / lmin[:, -1]))), Z


def closed_loop_matrices(p: DiscretePeriodicSystem, Fb: np.ndarray):
    r""":math:`(A + B_2FC_2,\ B_1 + B_2FD_{21},\ C_1 + D_{12}FC_2,\ D_{11} + D_{12}FD_{21})` of the
    loop plant (D22 = 0) closed by the static gain Fb."""
    return (
        p.A + p.B2 @ Fb @ p.C2,
        p.B1 + p.B2 @ Fb @ p.D21,
        p.C1 + p.D12 @ Fb @ p.C2,
        p.D11 + p.D12 @ Fb @ p.D21,
    )


@dataclass(frozen=True)
class StepEvaluation:
    r"""The step's value for one model at one gain, with what it was computed from.

    Attributes
    ----------
    value : float
        :math:`v(\bar F) = \sum_k\operatorname{tr}W^\star_k` (module docstring).
    gradient : ndarray, shape (N, m, p) or None
        :math:`\partial v/\partial\bar F_k` (None when not asked for).
    P : ndarray, shape (N, n, n)
        The smallest periodic fixed point :math:`P^\star` of G.
    W : ndarray, shape (N, m_w, m_w)
        :math:`W^\star_k = B_{cl,k}^T\varphi_{k^+}(P^\star_{k^+})B_{cl,k} + D_{cl,k}^TD_{cl,k}`.
    contraction : float
        Certified upper bound (below 1) on :math:`\rho(M_{N-1}\cdots M_0)` at
        :math:`P^\star`, from the Lyapunov certificate of :func:`_contraction_bound` (how far
        the gain is from the edge of the step's domain).
    margin : float
        :math:`b = \sum_k\operatorname{tr}Z_k`, :math:`Z_k = M_k^TZ_{k^+}M_k + I`: smooth in
        the gain and infinite on the edge of the step's domain (the barrier of
        :func:`exact_sof_step` is :math:`\log b`).
    margin_gradient : ndarray, shape (N, m, p) or None
        :math:`\partial b/\partial\bar F_k` (two more adjoint solves).
    newton_iterations : int
    """

    value: float
    gradient: np.ndarray | None
    P: np.ndarray
    W: np.ndarray
    contraction: float
    margin: float
    margin_gradient: np.ndarray | None
    newton_iterations: int


def _at(Pbar: np.ndarray, P: np.ndarray):
    r""":math:`S^T = (2\bar P - P)^{-1}\bar P` and :math:`\varphi(P) = \bar PS^T`; None if :math:`2\bar P - P \not\succ 0`."""
    X = 2.0 * Pbar - P
    try:
        L = np.linalg.cholesky(_sym(X))
    except np.linalg.LinAlgError:
        return None
    St = np.linalg.solve(_tr(L), np.linalg.solve(L, Pbar))
    return St, _sym(Pbar @ St)


def step_value(p: DiscretePeriodicSystem, Pbar: np.ndarray, Fb: np.ndarray, *, gradient: bool = True) -> StepEvaluation | None:
    r"""The step's value :math:`v(\bar F)` of one model, its fixed point and gradient (module docstring).

    Parameters
    ----------
    p : DiscretePeriodicSystem
        :math:`D_{22}`-free loop plant.
    Pbar : ndarray, shape (N, n, n)
        The linearization point :math:`\bar P_k`, symmetric positive definite.
    Fb : ndarray, shape (N, m, p)
        The loop gain.
    gradient : bool
        Also compute :math:`\partial v/\partial\bar F_k` (one more Lyapunov solve).

    Returns
    -------
    StepEvaluation or None
        None when Fb is outside the step's domain (no smallest fixed point with a
        contracting derivative: the step's LMIs have no solution with this gain).

    Notes
    -----
    No argument checks (this is the inner loop of :func:`exact_sof_step`, which checks).
    """
    A, B, C, D = closed_loop_matrices(p, Fb)
    CtC = _tr(C) @ C
    # the gramian is a lower bound of P* when A is stable; whatever the start, the checks
    # at the end (residual, 2 Pbar - P > 0, contracting M) certify the smallest fixed point
    P = _stein_reverse(A, CtC)
    scale = max(float(np.max(np.abs(P))), 1e-300)
    prev = math.inf
    for it in range(_NEWTON_MAX_ITER + 1):
        got = _at(Pbar, P)
        if got is None:
            return None
        St, Phi = got
        Stn, Phin = np.roll(St, -1, axis=0), np.roll(Phi, -1, axis=0)
        G = _sym(_tr(A) @ Phin @ A + CtC)
        res = float(np.max(np.abs(G - P))) / scale
        M = Stn @ A
        if res <= _NEWTON_TOL or (res <= _NEWTON_STALL and res > 0.9 * prev):
            break
        if it == _NEWTON_MAX_ITER or not math.isfinite(res):
            return None
        prev = res
        Pn = np.roll(P, -1, axis=0)
        P = _stein_reverse(M, _sym(G - _tr(M) @ Pn @ M))
        scale = max(float(np.max(np.abs(P))), 1e-300)
    bound = _contraction_bound(M)
    if bound is None or bound[0] >= 1.0:
        return None
    contraction, Z = bound
    W = _sym(_tr(B) @ Phin @ B + _tr(D) @ D)
    value = float(np.trace(W, axis1=1, axis2=2).sum())
    margin = float(np.trace(Z, axis1=1, axis2=2).sum())
    grad = margin_grad = None
    if gradient:
        B2t, C2t = _tr(p.B2), _tr(p.C2)
        SB = Stn @ B
        Y = _stein_forward(M, _sym(SB @ _tr(SB)))
        grad = 2.0 * (B2t @ Phin @ (A @ Y @ C2t + B @ _tr(p.D21)) + _tr(p.D12) @ (C @ Y @ C2t + D @ _tr(p.D21)))
        # d(sum tr Z): adjoint U of Z, then the adjoint Y' of P* for the forcing through M's dependence on P*
        U = _stein_forward(M, np.broadcast_to(np.eye(p.n_states), M.shape).copy())
        K = np.roll(Z, -1, axis=0) @ M @ U
        Xn_inv = np.linalg.inv(2.0 * np.roll(Pbar, -1, axis=0) - np.roll(P, -1, axis=0))
        Yp = _stein_forward(M, 2.0 * _sym(Xn_inv @ K @ _tr(M)))
        margin_grad = 2.0 * (B2t @ _tr(Stn) @ K @ C2t + B2t @ Phin @ A @ Yp @ C2t + _tr(p.D12) @ C @ Yp @ C2t)
    return StepEvaluation(value, grad, P, W, contraction, margin, margin_grad, it)


@dataclass(frozen=True)
class StepCertificate:
    r"""Explicit values that satisfy one model's step LMIs, checked by eigenvalues.

    Attributes
    ----------
    P, Q : ndarray, shape (N, n, n)
        :math:`P^\star_k` and the auxiliary :math:`\tilde Q_k = 2\bar P_k - P^\star_k`.
    W : ndarray, shape (N, m_w, m_w)
        :math:`W^\star_k`.
    value : float
        :math:`\sum_k\operatorname{tr}W^\star_k`: the guaranteed squared H2 cost of the
        gain on this model.
    min_eigenvalues : dict of str to float
        Per LMI family (``"observability"``, ``"cost"``, ``"tangent"``), the smallest over k
        of (smallest eigenvalue) / (largest absolute eigenvalue) of the assembled block.
    contraction : float
        Certified upper bound on :math:`\rho(M_{N-1}\cdots M_0)` at :math:`P^\star` (below 1).
    holds : bool
        Every relative smallest eigenvalue is at least :math:`-` ``LMI_TOL``.
    """

    P: np.ndarray
    Q: np.ndarray
    W: np.ndarray
    value: float
    min_eigenvalues: dict
    contraction: float
    holds: bool

    def summary(self) -> dict:
        """The figures without the matrices (for a result's history)."""
        return {
            "value": self.value,
            "min_eigenvalues": dict(self.min_eigenvalues),
            "contraction": self.contraction,
            "holds": self.holds,
        }


def step_certificate(
    p: DiscretePeriodicSystem, Pbar: np.ndarray, Fb: np.ndarray, P: np.ndarray, W: np.ndarray, *, contraction: float = math.nan
) -> StepCertificate:
    r"""Assemble the step's LMIs of one model at :math:`(\bar F, P, 2\bar P - P, W)` and check them.

    The blocks are built by :func:`lmi.formulations.static_output_feedback.model_lmis` (the
    formulation the SDP step solves) and evaluated at the values; each block's eigenvalues
    are computed in full.

    Parameters
    ----------
    p : DiscretePeriodicSystem
        :math:`D_{22}`-free loop plant.
    Pbar : ndarray, shape (N, n, n)
        Linearization point.
    Fb : ndarray, shape (N, m, p)
        Loop gain.
    P : ndarray, shape (N, n, n)
    W : ndarray, shape (N, m_w, m_w)
    contraction : float
        Reported as is.

    Returns
    -------
    StepCertificate
    """
    N = p.period
    Fvars, _ = gain_variables(N, p.ncon, p.nmeas, constant=False)
    lmis, Wvars = model_lmis(p, Pbar, Fvars, "")
    Q = 2.0 * Pbar - P
    values = {}
    for k in range(N):
        values[Fvars[k]] = Fb[k]
        values[Wvars[k]] = W[k]
    by_name = {v.name: v for lmi in lmis for v in lmi.variables}
    for k in range(N):
        values[by_name[f"P[{k}]"]] = P[k]
        values[by_name[f"Q[{k}]"]] = Q[k]
    worst = {"observability": math.inf, "cost": math.inf, "tangent": math.inf}
    for lmi in lmis:
        family = lmi.name.split("[", 1)[0]
        ev = np.linalg.eigvalsh(lmi.matrix(values))
        worst[family] = min(worst[family], float(ev[0]) / max(float(np.max(np.abs(ev))), 1e-300))
    holds = all(w >= -LMI_TOL for w in worst.values())
    return StepCertificate(P, Q, W, float(np.trace(W, axis1=1, axis2=2).sum()), worst, float(contraction), holds)


@dataclass(frozen=True)
class ExactSOFStep:
    r"""One exact convex step: the new loop gain, its value per model, and the certificates.

    Attributes
    ----------
    F : ndarray, shape (N, m, p)
        The new loop gain :math:`\bar F` (of the :math:`D_{22}`-free plants).
    values : list of float
        Per model :math:`v_i(\bar F) = \sum_k\operatorname{tr}W^{(i)\star}_k`, the
        guaranteed squared H2 norm of the gain on that model.
    gamma : float
        :math:`\max_iv_i`: the step's value (the SDP's :math:`\gamma`, or the single
        model's objective), within ``gap`` of its optimum.
    certificates : tuple of StepCertificate
        Per model, the step's LMIs at the new gain (all hold).
    gap : float
        Estimate of :math:`\gamma` minus the step's optimum (2V times the final barrier weight).
    evaluations : int
        Evaluations of all :math:`v_i` (each with its gradient).
    iterations : int
        Newton iterations of the barrier method.
    time_s : float
    """

    F: np.ndarray
    values: list
    gamma: float
    certificates: tuple
    gap: float
    evaluations: int
    iterations: int
    time_s: float

    def report(self) -> dict:
        """The ``solver`` entry of a design result (as :meth:`lmi.backends.solvers.SDPSolution.report`)."""
        return {
            "name": "exact step (periodic Lyapunov equations, barrier quasi-Newton)",
            "status": "solved",
            "raw_status": "certified",
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "time_s": self.time_s,
            "gap": self.gap,
            "sizes": {"name": "exact convex step (smallest periodic fixed point)"},
        }


def _check_inputs(step_models, Pbars, Fb, constant) -> tuple[list, list, np.ndarray]:
    if not isinstance(step_models, (list, tuple)) or not step_models:
        raise InvalidArgumentError("step_models", "must be a non-empty list of DiscretePeriodicSystem")
    try:
        models = check_sof_models(step_models[0], list(step_models[1:]))
    except InvalidArgumentError as exc:  # "plant" / "vertices" there: the models here
        raise InvalidArgumentError("step_models", f"{exc.argument}: {exc.message}") from None
    N, m, py = models[0].period, models[0].ncon, models[0].nmeas
    if not isinstance(Pbars, (list, tuple)) or len(Pbars) != len(models):
        raise InvalidArgumentError("Pbars", f"must be a list of {len(models)} arrays, one per model")
    checked = []
    for i, (p, Pb) in enumerate(zip(models, Pbars)):
        Pb = np.asarray(Pb, dtype=float)
        n = p.n_states
        if Pb.shape != (N, n, n) or not np.all(np.isfinite(Pb)):
            raise InvalidArgumentError("Pbars", f"model {i}: must be finite of shape ({N}, {n}, {n}), got {Pb.shape}")
        if not np.allclose(Pb, _tr(Pb), rtol=0.0, atol=1e-10 * max(1.0, float(np.max(np.abs(Pb))))):
            raise InvalidArgumentError("Pbars", f"model {i}: must be symmetric")
        try:
            np.linalg.cholesky(_sym(Pb))
        except np.linalg.LinAlgError:
            raise InvalidArgumentError("Pbars", f"model {i}: must be positive definite") from None
        checked.append(_sym(Pb))
    F = np.asarray(Fb, dtype=float)
    if F.shape != (N, m, py) or not np.all(np.isfinite(F)):
        raise InvalidArgumentError("Fb", f"must be a finite gain of shape ({N}, {m}, {py}), got {F.shape}")
    if constant and not np.allclose(F, F[0], rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(F))))):
        raise InvalidArgumentError("Fb", "must be the same gain at every step when constant=True")
    return models, checked, F


def _value_or_none(p, Pbar, F, gradient: bool = True) -> StepEvaluation | None:
    """:func:`step_value`, None also when a Stein solve fails (outside the domain, or inaccurate there)."""
    try:
        return step_value(p, Pbar, F, gradient=gradient)
    except (NumericalError, np.linalg.LinAlgError):
        return None


class _Point(NamedTuple):
    """The models at one packed gain: values, margins (log b) and their gradients, scaled."""

    v: np.ndarray
    g: np.ndarray
    beta: np.ndarray
    gb: np.ndarray
    evaluations: list


class _Objective:
    """The models' values and margins as functions of the packed gain x (counts evaluations)."""

    def __init__(self, models, Pbars, shape, constant: bool):
        self.models, self.Pbars, self.shape, self.constant = models, Pbars, shape, constant
        self.scale = 1.0
        self.count = 0

    def gain(self, x: np.ndarray) -> np.ndarray:
        N, m, py = self.shape
        if self.constant:
            return np.broadcast_to(x.reshape(m, py), (N, m, py)).copy()
        return x.reshape(N, m, py).copy()

    def _packed(self, G: np.ndarray) -> np.ndarray:
        return (G.sum(0) if self.constant else G).ravel()

    def __call__(self, x: np.ndarray) -> _Point | None:
        """The point at x, values scaled by 1/scale; None outside a model's domain."""
        self.count += 1
        F = self.gain(x)
        out = []
        for p, Pb in zip(self.models, self.Pbars):
            e = _value_or_none(p, Pb, F)
            if e is None:
                return None
            out.append(e)
        return _Point(
            np.array([e.value for e in out]) / self.scale,
            np.array([self._packed(e.gradient) for e in out]) / self.scale,
            np.log([e.margin for e in out]),
            np.array([self._packed(e.margin_gradient) / e.margin for e in out]),
            out,
        )


def _center_t(v: np.ndarray, mu: float) -> float:
    r"""The t minimizing :math:`t - \mu\sum_i\log(t - v_i)`: the root of :math:`\mu\sum_i 1/(t - v_i) = 1`."""
    V = v.size
    lo, hi = float(np.max(v)) + mu, float(np.max(v)) + V * mu  # f(lo) >= 0 >= f(hi)
    t = hi
    for _ in range(100):  # Newton from the right of the root: monotone (f convex, decreasing)
        c = t - v
        f = mu * float(np.sum(1.0 / c)) - 1.0
        if abs(f) <= 1e-15:
            break
        t = min(max(t + f / (mu * float(np.sum(1.0 / c**2))), lo), hi)
    return t


def _barrier(v: np.ndarray, g: np.ndarray, mu: float):
    """psi, its gradient and the barrier part of its Hessian (rank-one terms), and the weights 1/c."""
    t = _center_t(v, mu)
    c = t - v
    psi = t - mu * float(np.sum(np.log(c)))
    lam = mu / c
    grad = lam @ g
    # Hessian of psi = sum_i lam_i B_i / ... : H_xx - H_xt H_tt^-1 H_tx, with H_xx = mu sum(g g^T / c^2 + B / c)
    w = mu / c**2
    gw = w @ g
    H_rank = (g.T * w) @ g - np.outer(gw, gw) / float(np.sum(w))
    return psi, grad, H_rank, lam


def _fd_hessians(objective: _Objective, x: np.ndarray, at: _Point) -> np.ndarray:
    """Forward differences of the gradients of every v_i and log b_i at x, made positive semidefinite."""
    grads = np.concatenate([at.g, at.gb])
    d = x.size
    H = np.zeros((grads.shape[0], d, d))
    h0 = 1e-6 * max(1.0, float(np.max(np.abs(x))))
    for j in range(d):
        h = h0
        for _ in range(20):
            e = np.zeros(d)
            e[j] = h
            got = objective(x + e)
            if got is not None:
                H[:, :, j] = (np.concatenate([got.g, got.gb]) - grads) / h
                break
            h *= 0.25
        else:
            raise ConvergenceError("exact step: no feasible finite-difference point around the current gain")
    w, U = np.linalg.eigh(0.5 * (H + _tr(H)))
    return (U * np.maximum(w, 0.0)[:, None, :]) @ _tr(U)


def _bfgs(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """BFGS update of a convex function's Hessian model (skipped when the curvature is not positive)."""
    sy = float(s @ y)
    Bs = B @ s
    sBs = float(s @ Bs)
    if sy <= 1e-12 * np.linalg.norm(s) * np.linalg.norm(y) or sBs <= 0.0:
        return B
    return B - np.outer(Bs, Bs) / sBs + np.outer(y, y) / sy


def _newton_direction(H: np.ndarray, grad: np.ndarray) -> np.ndarray:
    d = H.shape[0]
    reg = 1e-12 * max(float(np.trace(H)) / d, 1e-300)
    for _ in range(12):
        try:
            L = np.linalg.cholesky(H + reg * np.eye(d))
            return -np.linalg.solve(L.T, np.linalg.solve(L, grad))
        except np.linalg.LinAlgError:
            reg *= 100.0
    return -grad / max(float(np.max(np.abs(np.diag(H)))), 1e-300)


def _psi(at: _Point, mu: float):
    """The barrier function at a point: value, gradient and the Hessian weights of the model Hessians."""
    psi, grad, H_rank, lam = _barrier(at.v, at.g, mu)
    weights = np.concatenate([lam, np.full(at.beta.size, mu)])
    return psi + mu * float(np.sum(at.beta)), grad + mu * at.gb.sum(0), H_rank, weights


def _minimize_worst_case(obj: _Objective, x: np.ndarray, at: _Point, rtol: float, max_evaluations: int):
    r"""The barrier method of the module docstring from x; returns ``(x, point, mu, iterations)``.

    :math:`\psi_\mu = \min_t[t - \mu\sum_i\log(t - v_i)] + \mu\sum_i\log b_i`, centered by damped
    Newton steps on a Hessian made of the exact barrier terms and BFGS models of
    :math:`\nabla^2v_i` and :math:`\nabla^2\log b_i`; then :math:`\mu` shrinks twentyfold until the
    gap :math:`2V\mu` is below ``rtol`` times the value.
    """
    Bs = _fd_hessians(obj, x, at)
    V = at.v.size
    mu, iterations = 0.1 / V, 0
    while True:
        for _ in range(200):
            psi, grad, H_rank, weights = _psi(at, mu)
            step = _newton_direction(H_rank + np.einsum("i,ijk->jk", weights, Bs), grad)
            decrement = -float(grad @ step)
            if decrement <= 1e-2 * V * mu or obj.count >= max_evaluations:
                break
            iterations += 1
            alpha, moved = 1.0, False
            while alpha > 1e-12 and obj.count < max_evaluations:
                got = obj(x + alpha * step)
                if got is not None and _psi(got, mu)[0] <= psi - 0.25 * alpha * decrement:
                    s = alpha * step
                    dg = np.concatenate([got.g - at.g, got.gb - at.gb])
                    Bs = np.array([_bfgs(Bi, s, y) for Bi, y in zip(Bs, dg)])
                    x, at, moved = x + s, got, True
                    break
                alpha *= 0.5
            if not moved:
                break
        if 2 * V * mu <= rtol * float(np.max(at.v)) or obj.count >= max_evaluations:
            return x, at, mu, iterations
        mu = max(mu / 20.0, 0.5 * rtol * float(np.max(at.v)) / (2 * V))


def exact_sof_step(
    step_models,
    Pbars,
    Fb,
    *,
    constant: bool = False,
    rtol: float = 1e-9,
    max_evaluations: int = 2000,
) -> ExactSOFStep:
    r"""The convex step of multi-model static output feedback, solved exactly (module docstring).

    Minimizes :math:`\max_iv_i(\bar F)` -- the optimum of the SDP
    :func:`lmi.formulations.static_output_feedback.multimodel_sof_lmi` at the same
    linearization points -- from the current gain, and returns the new gain with per-model
    certificates that the step's LMIs hold.

    Parameters
    ----------
    step_models : sequence of DiscretePeriodicSystem
        :math:`D_{22}`-free loop plants (same period, controls, measurements, disturbances
        and performance outputs and :math:`D_{22}`; any state dimensions), whole -- no
        truncation is needed.
    Pbars : sequence of ndarray
        Per model its linearization point :math:`\bar P^{(i)}_k`, shape (N, n_i, n_i),
        symmetric positive definite (e.g. the closed-loop observability gramians at ``Fb``).
    Fb : array_like, shape (N, m, p)
        The current loop gain; it must lie in every model's step domain (it does at its own
        gramians).
    constant : bool
        One gain for the whole period.
    rtol : float
        Relative duality gap at which the barrier method stops.
    max_evaluations : int
        Most evaluations of all :math:`v_i`; the best point so far is returned when reached.

    Returns
    -------
    ExactSOFStep

    Raises
    ------
    InvalidArgumentError
        Malformed ``step_models`` (as :func:`~lmi.formulations.static_output_feedback.check_sof_models`),
        ``Pbars`` (count, shape, symmetry, definiteness), ``Fb`` (shape, non-finite, not
        constant with ``constant=True``, or outside a model's step domain), ``constant``,
        ``rtol`` or ``max_evaluations``.
    ConvergenceError
        No feasible point near the current gain for the finite-difference Hessians.
    SelfCheckError
        A certificate of the new gain does not hold.

    Examples
    --------
    One stable scalar plant with :math:`\bar P` its closed-loop gramian at :math:`\bar F = 0`;
    the step improves on the open loop's guaranteed cost:

    >>> import numpy as np
    >>> from periodic.systems import DiscretePeriodicSystem
    >>> A = np.full((2, 1, 1), 0.5); B = np.array([[[1.0, 0.0, 1.0]]] * 2)
    >>> C = np.array([[[1.0], [0.0], [1.0]]] * 2); D = np.zeros((2, 3, 3)); D[:, 1, 2] = 1.0; D[:, 2, 1] = 1.0
    >>> p = DiscretePeriodicSystem(A, B, C, D, ncon=1, nmeas=1)
    >>> Pbar = np.full((2, 1, 1), 4.0 / 3.0)
    >>> step = exact_sof_step([p], [Pbar], np.zeros((2, 1, 1)), constant=True)
    >>> bool(step.gamma < 2 * 4.0 / 3.0 and all(c.holds for c in step.certificates))
    True
    """
    t0 = time.perf_counter()
    constant = boolean("constant", constant)
    rtol = positive_number("rtol", rtol)
    max_evaluations = positive_integer("max_evaluations", max_evaluations)
    models, Pbars, F = _check_inputs(step_models, Pbars, Fb, constant)
    x = (F[0] if constant else F).ravel().copy()
    obj = _Objective(models, Pbars, F.shape, constant)
    first = obj(x)
    if first is None:
        bad = [i for i, (p, Pb) in enumerate(zip(models, Pbars)) if _value_or_none(p, Pb, F, gradient=False) is None]
        raise InvalidArgumentError("Fb", f"is outside the step's domain of model(s) {bad} (the step's LMIs have no "
                                         "solution with this gain); linearize at a stabilizing gain's gramians")
    obj.scale = max(float(np.max(first.v)), 1e-300)  # values of order one
    x, at, mu, iterations = _minimize_worst_case(obj, x, first._replace(v=first.v / obj.scale, g=first.g / obj.scale),
                                                 rtol, max_evaluations)
    V = len(models)
    evals = at.evaluations
    Fnew = obj.gain(x)
    certs = tuple(step_certificate(p, Pb, Fnew, e.P, e.W, contraction=e.contraction) for p, Pb, e in zip(models, Pbars, evals))
    bad = [i for i, c in enumerate(certs) if not c.holds]
    if bad:
        raise SelfCheckError(f"exact step: the step LMIs of model(s) {bad} do not hold at the new gain "
                             f"(smallest relative eigenvalues {[certs[i].min_eigenvalues for i in bad]})")
    values = [c.value for c in certs]
    return ExactSOFStep(Fnew, values, max(values), certs, 2 * V * mu * obj.scale, obj.count, iterations, time.perf_counter() - t0)
