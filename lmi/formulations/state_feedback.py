r"""Periodic LMI formulations as data (:class:`~lmi.problem.SDP`), solver independent.

Conventions (DESIGN.md): k = 0..N-1, :math:`k^+ = (k+1) \bmod N`; the generalized plant

.. math::

    x_{k+1} = A_kx_k + B_{1k}w_k + B_{2k}u_k,\qquad z_k = C_{1k}x_k + D_{11k}w_k + D_{12k}u_k,

feedback ``u = K x``; the H2 norm is the *sum* over one period,
:math:`\|G\|_2^2 = \sum_k\operatorname{tr}(C_kX_kC_k^T + D_kD_k^T)` (the H2 norm of the
lifted system, :func:`periodic.analysis.h2.h2_norm`), and every cost below is in that
normalization.  LMIs are posed non-strictly (the H2 optima are infima on the boundary);
every design built on them is certified afterwards.

Formulations
------------
* :func:`lyapunov_stability_lmi` -- periodic Lyapunov lemma, cyclic
  (:math:`P_k - A_k^TP_{k^+}A_k \succeq I`, :math:`P_k \succeq 0`; Bittanti, Bolzern &
  Colaneri 1984; Bittanti & Colaneri, *Periodic Systems*, Springer 2009, Ch. 3) and
  lifted (:math:`P - \Phi^TP\Phi \succeq I` on the monodromy).
* :func:`h2_analysis_lmi` -- H2 norm of a given periodic system from the observability
  form, cyclic (:math:`P_k \succeq A_k^TP_{k^+}A_k + C_k^TC_k`,
  :math:`W_k \succeq B_k^TP_{k^+}B_k`) or lifted (the same on the time-lifted LTI system,
  Meyer & Burrus 1975).
* :func:`state_feedback_dual_lmi` -- H2 state-feedback synthesis with
  :math:`X_k \succ 0`, :math:`Y_k = K_kX_k`, :math:`W_k` and two LMIs per step coupling
  :math:`X_k` and :math:`X_{k^+}` (De Souza & Trofino, IJC 73(8), 2000; Farges, Peaucelle,
  Arzelier & Daafouz, SCL 56(2), 2007).
* :func:`state_feedback_riccati_lmi` -- the same synthesis problem through its Lagrange
  dual, the periodic Riccati inequality in :math:`P` (Balakrishnan & Vandenberghe, IEEE TAC
  48(1), 2003, for the LTI duality; Bittanti & Colaneri 2009 for the periodic comparison
  theorem), posed on a partition of the period into segments.  One step per segment is the
  cyclic form (blocks of size n + m); one segment is the *lifted* form (one block of size
  n + Nm on the time-lifted system plus N small noise blocks).  This family is the
  scalable one (see ``benchmarks/lmi.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.transforms.lifting import lift
from periodic.systems import DiscretePeriodicSystem

from lmi.problem import LMI, SDP, Linear, Variable, trace

__all__ = [
    "LyapunovLMI",
    "H2AnalysisLMI",
    "StateFeedbackDualLMI",
    "StateFeedbackRiccatiLMI",
    "lyapunov_stability_lmi",
    "h2_analysis_lmi",
    "state_feedback_dual_lmi",
    "state_feedback_riccati_lmi",
    "segment_boundaries",
    "segment_maps",
    "check_synthesis_plant",
    "compressed_output",
]

_FORMS = ("cyclic", "lifted")


def _tr(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _check_form(form: str) -> str:
    if form not in _FORMS:
        raise InvalidArgumentError("form", f"must be one of {_FORMS}, got {form!r}")
    return form


def _check_discrete(plant, name: str = "plant") -> DiscretePeriodicSystem:
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError(name, f"must be a DiscretePeriodicSystem, got {type(plant).__name__}")
    return plant


def check_synthesis_plant(plant) -> DiscretePeriodicSystem:
    """A discrete plant with controls and a full-column-rank D12 (else InvalidArgumentError)."""
    plant = _check_discrete(plant)
    if plant.ncon == 0:
        raise InvalidArgumentError("plant", "has no control inputs: set ncon (the last ncon inputs are u)")
    D12 = plant.D12
    R = _tr(D12) @ D12
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.abs(R).max())):
        raise InvalidArgumentError("D12", "must have full column rank at every k (R = D12'D12 must be positive definite)")
    return plant


def compressed_output(C1: np.ndarray, D12: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Per step, :math:`(\tilde C_k, \tilde D_k)` with the fewest rows and the same Gram matrix.

    :math:`[\tilde C_k\ \tilde D_k] = R_k` from the QR factorization
    :math:`[C_{1k}\ D_{12k}] = Q_kR_k`, so :math:`\|C_{1k}x + D_{12k}u\| =
    \|\tilde C_kx + \tilde D_ku\|` for all x, u, with :math:`\min(p_z, n+m)` rows: the
    output blocks of the dual LMIs shrink when :math:`p_z > n + m` (e.g. the sampled-data
    plants of :mod:`lmi.design.sampled_data`).
    """
    n = C1.shape[2]
    R = np.linalg.qr(np.concatenate([C1, D12], axis=2), mode="r")
    return R[:, :, :n], R[:, :, n:]


# -- stability and analysis -----------------------------------------------------------


@dataclass(frozen=True)
class LyapunovLMI:
    """Stability LMI; ``P`` holds the Lyapunov matrices (one for the lifted form)."""

    sdp: SDP
    form: str
    P: tuple[Variable, ...]


def lyapunov_stability_lmi(A, *, form: str = "cyclic") -> LyapunovLMI:
    r"""Periodic Lyapunov stability as an SDP (feasible iff :math:`\rho(\Phi) < 1`).

    Cyclic (N LMIs of size n, plus :math:`P_k \succeq 0`):

    .. math::

        \min \sum_k \operatorname{tr}P_k \quad\text{s.t.}\quad
        P_k - A_k^TP_{k^+}A_k \succeq I,\quad P_k \succeq 0 .

    Lifted (one LMI of size n on the monodromy :math:`\Phi = A_{N-1}\cdots A_0`):
    :math:`\min\operatorname{tr}P` s.t. :math:`P - \Phi^TP\Phi \succeq I`, :math:`P\succeq0`.

    The LMIs are homogeneous in P, so the margin I is a normalization, not a restriction.
    The minimizer is the periodic Lyapunov solution :math:`P_k = A_k^TP_{k^+}A_k + I`
    (resp. :math:`P = \Phi^TP\Phi + I`), which is how the tests check it.  The lifted form
    forms the product :math:`\Phi`, whose entries scale like :math:`\rho^N`: use it for
    short periods or moderate multipliers.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 3 or A.shape[1] != A.shape[2]:
        raise InvalidArgumentError("A", f"must have shape (N, n, n), got {A.shape}")
    form = _check_form(form)
    N, n, _ = A.shape
    I = np.eye(n)
    if form == "cyclic":
        P = tuple(Variable.sym(f"P[{k}]", n) for k in range(N))
        lmis = []
        for k in range(N):
            lmis.append(LMI.from_blocks(f"lyapunov[{k}]", [[P[k] - A[k].T @ P[(k + 1) % N] @ A[k] - I]]))
            lmis.append(LMI.from_blocks(f"positive[{k}]", [[P[k]]]))
        objective = sum((trace(p) for p in P), Linear())
        ref = "periodic Lyapunov lemma, cyclic form (Bittanti & Colaneri 2009, Ch. 3)"
        return LyapunovLMI(SDP("periodic Lyapunov stability (cyclic)", objective, tuple(lmis), reference=ref), form, P)
    Phi = I
    for k in range(N):
        Phi = A[k] @ Phi
    P0 = Variable.sym("P", n)
    lmis = (LMI.from_blocks("lyapunov", [[P0 - Phi.T @ P0 @ Phi - I]]), LMI.from_blocks("positive", [[P0]]))
    ref = "discrete Lyapunov lemma on the monodromy matrix (lifted form)"
    return LyapunovLMI(SDP("periodic Lyapunov stability (lifted)", trace(P0), lmis, reference=ref), form, (P0,))


@dataclass(frozen=True)
class H2AnalysisLMI:
    """H2 analysis SDP; its optimal value is :math:`\\|G\\|_2^2` (sum convention)."""

    sdp: SDP
    form: str
    P: tuple[Variable, ...]
    W: tuple[Variable, ...]


def h2_analysis_lmi(system, *, form: str = "cyclic") -> H2AnalysisLMI:
    r"""H2 norm of a discrete periodic system as an SDP (observability form).

    Cyclic (Bittanti & Colaneri 2009, Ch. 9; Farges et al. 2007, Lemma 1):

    .. math::

        \min \sum_k \operatorname{tr}W_k + \sum_k\|D_k\|_F^2 \quad\text{s.t.}\quad
        P_k - A_k^TP_{k^+}A_k - C_k^TC_k \succeq 0,\quad
        W_k - B_k^TP_{k^+}B_k \succeq 0 .

    Lifted: with the time-lifted system :math:`(\Phi, \bar B, \bar C, \bar D)`
    (:func:`periodic.transforms.lifting.lift`), :math:`\min \operatorname{tr}\bar W +
    \|\bar D\|_F^2` s.t. :math:`P - \Phi^TP\Phi - \bar C^T\bar C \succeq 0`,
    :math:`\bar W - \bar B^TP\bar B \succeq 0` (blocks n and N m).

    Both optima equal :math:`\|G\|_2^2`; all inputs are disturbances and all outputs
    performance outputs (pass ``plant.performance_channel()`` or a closed loop).
    """
    s = _check_discrete(system, "system")
    form = _check_form(form)
    N, n, m = s.period, s.n_states, s.n_inputs
    A, B, C, D = s.A, s.B, s.C, s.D
    if form == "cyclic":
        P = tuple(Variable.sym(f"P[{k}]", n) for k in range(N))
        W = tuple(Variable.sym(f"W[{k}]", m) for k in range(N))
        lmis = []
        for k in range(N):
            Pn = P[(k + 1) % N]
            lmis.append(LMI.from_blocks(f"observability[{k}]", [[P[k] - A[k].T @ Pn @ A[k] - C[k].T @ C[k]]]))
            lmis.append(LMI.from_blocks(f"cost[{k}]", [[W[k] - B[k].T @ Pn @ B[k]]]))
        objective = sum((trace(w) for w in W), Linear(float(np.sum(D * D))))
        ref = "periodic H2 norm, observability form (Bittanti & Colaneri 2009, Ch. 9)"
        return H2AnalysisLMI(SDP("periodic H2 analysis (cyclic)", objective, tuple(lmis), reference=ref), form, P, W)
    L = lift(s)
    Phi, Bb, Cb, Db = (np.asarray(M, dtype=float) for M in (L.A, L.B, L.C, L.D))
    P0 = Variable.sym("P", n)
    W0 = Variable.sym("W", N * m)
    lmis = (
        LMI.from_blocks("observability", [[P0 - Phi.T @ P0 @ Phi - Cb.T @ Cb]]),
        LMI.from_blocks("cost", [[W0 - Bb.T @ P0 @ Bb]]),
    )
    objective = trace(W0) + float(np.sum(Db * Db))
    ref = "H2 norm of the time-lifted LTI system (Meyer & Burrus 1975; Bittanti & Colaneri 2009, Ch. 6)"
    return H2AnalysisLMI(SDP("periodic H2 analysis (lifted)", objective, lmis, reference=ref), form, (P0,), (W0,))


# -- state-feedback synthesis -----------------------------------------------------------


@dataclass(frozen=True)
class StateFeedbackDualLMI:
    """The (X, Y, W) synthesis SDP; optimal value = upper bound on :math:`\\|T_{zw}\\|_2^2`."""

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    W: tuple[Variable, ...]

    def h2_bound(self, values, objective: float) -> float:
        """The H2 norm bound of a solution (sqrt of the objective)."""
        return math.sqrt(max(objective, 0.0))


def state_feedback_dual_lmi(plant) -> StateFeedbackDualLMI:
    r"""Cyclic H2 state-feedback LMIs in :math:`(X_k, Y_k, W_k)`, :math:`K_k = Y_kX_k^{-1}`.

    De Souza & Trofino (2000) / Farges et al. (2007), with the change of variables
    :math:`Y_k = K_kX_k`:

    .. math::

        \min\sum_k\operatorname{tr}W_k\quad\text{s.t.}\quad
        \begin{bmatrix} X_{k^+} & A_kX_k + B_{2k}Y_k & B_{1k}\\ \star & X_k & 0\\
        \star & 0 & I\end{bmatrix}\succeq 0,\quad
        \begin{bmatrix} W_k & C_{1k}X_k + D_{12k}Y_k & D_{11k}\\ \star & X_k & 0\\
        \star & 0 & I\end{bmatrix}\succeq 0 .

    As posed here (equivalent, smaller blocks): the identity border of the first LMI is
    eliminated exactly (Schur complement on the constant identity block), which moves
    :math:`B_1B_1^T` into the diagonal block, :math:`\begin{bmatrix} X_{k^+} - B_{1k}B_{1k}^T
    & A_kX_k + B_{2k}Y_k\\ \star & X_k\end{bmatrix}\succeq 0` (size 2n); the feedthrough
    :math:`D_{11}` adds the constant :math:`\sum_k\|D_{11k}\|_F^2` to the cost (the state
    is uncorrelated with the current disturbance), and :math:`[C_1\ D_{12}]` is replaced by
    its triangular factor (:func:`compressed_output`), giving
    :math:`\begin{bmatrix} W_k & \tilde C_{1k}X_k + \tilde D_{12k}Y_k\\ \star & X_k
    \end{bmatrix}\succeq 0` (size :math:`\min(p_z, n+m) + n`).  Together they say
    :math:`X_{k^+} \succeq (A+B_2K)X_k(A+B_2K)^T + B_1B_1^T` and
    :math:`W_k \succeq (C_1+D_{12}K)X_k(\cdot)^T`, so the optimum is the H2-optimal cost
    (sum convention) and :math:`X_k` the closed-loop covariance.
    """
    p = check_synthesis_plant(plant)
    N, n, m = p.period, p.n_states, p.ncon
    A, B1, B2 = p.A, p.B1, p.B2
    C1, D12 = compressed_output(p.C1, p.D12)
    pz = C1.shape[1]
    X = tuple(Variable.sym(f"X[{k}]", n) for k in range(N))
    Y = tuple(Variable.full(f"Y[{k}]", m, n) for k in range(N))
    W = tuple(Variable.sym(f"W[{k}]", pz) for k in range(N))
    lmis = []
    for k in range(N):
        Xn = X[(k + 1) % N]
        lmis.append(
            LMI.from_blocks(f"dynamics[{k}]", [[Xn - B1[k] @ B1[k].T, A[k] @ X[k] + B2[k] @ Y[k]], [None, X[k]]])
        )
        lmis.append(LMI.from_blocks(f"output[{k}]", [[W[k], C1[k] @ X[k] + D12[k] @ Y[k]], [None, X[k]]]))
    objective = sum((trace(w) for w in W), Linear(float(np.sum(p.D11 * p.D11))))
    ref = "De Souza & Trofino, IJC 73(8), 2000; Farges, Peaucelle, Arzelier & Daafouz, SCL 56(2), 2007"
    sdp = SDP("periodic H2 state feedback, cyclic (X, Y, W) LMIs", objective, tuple(lmis), reference=ref)
    return StateFeedbackDualLMI(sdp, X, Y, W)


def segment_boundaries(N: int, segments: int) -> tuple[int, ...]:
    """Boundaries 0 = k_0 < k_1 < ... < k_S = N of S nearly equal segments of the period."""
    if isinstance(segments, bool) or int(segments) != segments or not 1 <= int(segments) <= N:
        raise InvalidArgumentError("segments", f"must be an integer in [1, {N}] (the period), got {segments!r}")
    return tuple(int(round(x)) for x in np.linspace(0, N, int(segments) + 1))


def segment_maps(A, B, C, D, a: int, b: int):
    r"""Lifted maps of the steps a..b-1 (b > a, or b = a for the empty segment).

    With :math:`\bar u = [u_a; \dots; u_{b-1}]`: :math:`x_b = \Phi x_a + \Psi\bar u` and
    :math:`\bar z = [z_a; \dots; z_{b-1}] = \mathcal Cx_a + \mathcal D\bar u`, where
    :math:`z_k = C_kx_k + D_ku_k` (:math:`\mathcal D` block lower triangular).

    Returns
    -------
    Phi, Psi, Cbar, Dbar : ndarray
        Shapes (n, n), (n, L m), (L p, n), (L p, L m) with L = b - a.
    """
    n, m, p = A.shape[1], B.shape[2], C.shape[1]
    L = b - a
    Phi = np.eye(n)
    Psi = np.zeros((n, L * m))
    Cbar = np.zeros((L * p, n))
    Dbar = np.zeros((L * p, L * m))
    for i, k in enumerate(range(a, b)):
        Cbar[i * p : (i + 1) * p] = C[k] @ Phi
        Dbar[i * p : (i + 1) * p, : i * m] = C[k] @ Psi[:, : i * m]
        Dbar[i * p : (i + 1) * p, i * m : (i + 1) * m] = D[k]
        Psi[:, : i * m] = A[k] @ Psi[:, : i * m]
        Psi[:, i * m : (i + 1) * m] = B[k]
        Phi = A[k] @ Phi
    return Phi, Psi, Cbar, Dbar


@dataclass(frozen=True)
class StateFeedbackRiccatiLMI:
    r"""The Riccati-inequality synthesis SDP on segments of the period.

    ``P[s]`` is :math:`P_{k_s}` at the boundary ``boundaries[s]``; ``W[j]`` bounds the cost
    of the disturbance injected at step j; ``h2_squared`` is
    :math:`\sum_j\operatorname{tr}W_j + \sum_j\|D_{11j}\|_F^2`.  :meth:`h2_bound` evaluates
    it at a solution: a lower bound on the optimal H2 norm (for every feasible point),
    attained at the stabilizing periodic Riccati solution.
    """

    sdp: SDP
    boundaries: tuple[int, ...]
    P: tuple[Variable, ...]
    W: tuple[Variable, ...]
    h2_squared: Linear

    def h2_bound(self, values, objective: float) -> float:
        return math.sqrt(max(self.h2_squared.value(values), 0.0))


def state_feedback_riccati_lmi(plant, *, segments: int | None = None) -> StateFeedbackRiccatiLMI:
    r"""H2 state feedback as the periodic Riccati inequality, cyclic or lifted over segments.

    **Cyclic form** (``segments = N``; Lagrange dual of :func:`state_feedback_dual_lmi`):
    with :math:`T_k = [A_k\ B_{2k}]`, :math:`E = [I\ 0]`, :math:`F_k = [C_{1k}\ D_{12k}]`,

    .. math::

        \max_{P} \sum_k \operatorname{tr}W_k + \sum_k\|D_{11k}\|_F^2 \quad\text{s.t.}\quad
        \begin{bmatrix} A_k^TP_{k^+}A_k - P_k + Q_k & A_k^TP_{k^+}B_{2k} + S_k\\
        \star & R_k + B_{2k}^TP_{k^+}B_{2k}\end{bmatrix}
        = T_k^TP_{k^+}T_k - E^TP_kE + F_k^TF_k \succeq 0,\qquad
        W_k \preceq B_{1k}^TP_{k^+}B_{1k},

    :math:`Q = C_1^TC_1`, :math:`S = C_1^TD_{12}`, :math:`R = D_{12}^TD_{12}`.  By the Schur
    complement the first LMI is the Riccati inequality :math:`P_k \preceq
    \mathcal R_k(P_{k^+})`; every solution lies below the stabilizing solution (comparison
    theorem, Bittanti & Colaneri 2009), so the maximum is attained there and equals the
    H2-optimal cost (sum convention).  Blocks: N of size n + m and N of size :math:`m_w`.

    **Segments.**  Split the period at :math:`0 = k_0 < \dots < k_S = N` and keep only
    :math:`P_{k_s}`.  Because :math:`\mathcal R_k` is monotone, "there are
    :math:`P_{k_s+1},\dots` with :math:`P_k \preceq \mathcal R_k(P_{k+1})`" is equivalent to
    :math:`P_{k_s} \preceq \mathcal R_{k_s}\circ\dots\circ\mathcal R_{k_{s+1}-1}(P_{k_{s+1}})`,
    and the composition is the deterministic LQ Riccati map of the segment lifted in time
    (:func:`segment_maps`: :math:`x_{k_{s+1}} = \Phi x_{k_s} + \Psi\bar u`,
    :math:`\bar z = \mathcal Cx_{k_s} + \mathcal D\bar u`).  So, with
    :math:`T = [\Phi\ \Psi]`, :math:`F = [\mathcal C\ \mathcal D]`,

    .. math::

        T^TP_{k_{s+1}}T - E^TP_{k_s}E + F^TF \succeq 0 \qquad (\text{size } n + (k_{s+1}-k_s)m),

    and the disturbance of step j (:math:`k_s \le j < k_{s+1}`), which enters
    :math:`x_{j+1}`, costs :math:`B_{1j}^T\,\mathcal R_{j+1}\circ\dots(P_{k_{s+1}})B_{1j}`; with
    the maps of the sub-segment :math:`j+1..k_{s+1}-1` and
    :math:`T_j = [\Phi_jB_{1j}\ \Psi_j]`, :math:`F_j = [\mathcal C_jB_{1j}\ \mathcal D_j]`,

    .. math::

        T_j^TP_{k_{s+1}}T_j - E^TW_jE + F_j^TF_j \succeq 0
        \qquad(\text{size } m_w + (k_{s+1}-j-1)m) .

    **Objective.**  The SDP maximizes :math:`\sum_j\operatorname{tr}W_j + \rho\sum_s
    \operatorname{tr}P_{k_s}`, :math:`\rho = 10^{-2}\sum_k\|B_{1k}\|_F^2/(Nn)`.  The stabilizing
    solution is the *largest* feasible P, so it maximizes every monotone objective and the
    extra term does not move the optimizer; it makes the maximizer unique (with a rank-
    deficient :math:`B_1` the cost alone leaves P free in unexcited directions, and the
    interior-point solution of that face need not give a stabilizing gain) and it detects
    non-stabilizability in every direction (the SDP becomes unbounded).  The H2 value is
    :math:`\sum_j\operatorname{tr}W_j + \sum_j\|D_{11j}\|_F^2` at the solution
    (``h2_squared``).

    ``segments = 1`` is the **lifted** form (Meyer & Burrus lifting of the whole period:
    one block of size n + Nm and N noise blocks, one Lyapunov variable).  Fewer segments
    mean fewer and denser unknowns -- the cost of an interior-point iteration drops from
    :math:`\approx N(t(n+m)+2t(n))^3` to :math:`\approx(t(n+Nm) + t(n))^3` -- at the price of
    products of up to :math:`k_{s+1}-k_s` matrices :math:`A_k` in the data.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant, ``ncon`` controls, :math:`D_{12}` of full column rank.
    segments : int, optional
        Number of segments S (1..N); default N (cyclic).

    Returns
    -------
    StateFeedbackRiccatiLMI
        The gains follow from the optimal :math:`P_{k_s}` by the Riccati recursion inside
        the segments (:func:`lmi.design.state_feedback.gains_from_riccati_lmi`).
    """
    p = check_synthesis_plant(plant)
    N, n, mw = p.period, p.n_states, p.n_disturbances
    bounds = segment_boundaries(N, N if segments is None else segments)
    S = len(bounds) - 1
    A, B1, B2, C1, D11, D12 = p.A, p.B1, p.B2, p.C1, p.D11, p.D12
    P = tuple(Variable.sym(f"P[{bounds[s]}]", n) for s in range(S))
    W = tuple(Variable.sym(f"W[{j}]", mw) for j in range(N)) if mw else ()
    lmis = []
    for s in range(S):
        a, b = bounds[s], bounds[s + 1]
        Pa, Pb = P[s], P[(s + 1) % S]
        Phi, Psi, Cb, Db = segment_maps(A, B2, C1, D12, a, b)
        T = np.hstack([Phi, Psi])
        F = np.hstack([Cb, Db])
        E = np.hstack([np.eye(n), np.zeros((n, Psi.shape[1]))])
        lmis.append(LMI.from_blocks(f"riccati[{a}:{b}]", [[T.T @ Pb @ T - E.T @ Pa @ E + F.T @ F]]))
        for j in range(a, b) if mw else ():
            Phj, Psj, Cbj, Dbj = segment_maps(A, B2, C1, D12, j + 1, b)
            Tj = np.hstack([Phj @ B1[j], Psj])
            Fj = np.hstack([Cbj @ B1[j], Dbj])
            Ej = np.hstack([np.eye(mw), np.zeros((mw, Psj.shape[1]))])
            lmis.append(LMI.from_blocks(f"noise[{j}]", [[Tj.T @ Pb @ Tj - Ej.T @ W[j] @ Ej + Fj.T @ Fj]]))
    h2_squared = sum((trace(w) for w in W), Linear(float(np.sum(D11 * D11))))
    rho = 1e-2 * (float(np.sum(B1 * B1)) / (N * n) or 1.0)
    objective = -(h2_squared + sum((trace(Pv) for Pv in P), Linear()) * rho)
    kind = "cyclic" if S == N else ("lifted" if S == 1 else f"{S} lifted segments")
    ref = (
        "periodic Riccati inequality (Lagrange dual of De Souza & Trofino 2000; Balakrishnan & "
        "Vandenberghe, IEEE TAC 48(1), 2003; Bittanti & Colaneri 2009), segments lifted in time"
    )
    sdp = SDP(f"periodic H2 state feedback, Riccati-inequality LMI ({kind})", objective, tuple(lmis), reference=ref)
    return StateFeedbackRiccatiLMI(sdp, bounds, P, W, h2_squared)
