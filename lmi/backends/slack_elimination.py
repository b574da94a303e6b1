r"""Closed-form elimination of cone-local slack blocks from the normal equations.

A cost LMI of the form

.. math::

    \begin{bmatrix} W & B(v) \\ B(v)^T & N(v)\end{bmatrix} \succeq 0,

whose slack W (p x p, symmetric) occurs in no other cone -- only in dense orthant rows
such as :math:`\gamma \ge \sum_k\operatorname{tr}W_k` -- contributes to the normal matrix
the quadratic form :math:`\operatorname{tr}(T\Delta T\Delta)` (T the cone's scaling
:math:`S_c` of :mod:`lmi.backends.structured`, :math:`\Delta` the cone's matrix of a
direction).  Eliminating W by a block Cholesky step costs, per cone, a factor of the
:math:`t_p \times t_p` block (:math:`t_p = p(p+1)/2`) and an update of all the cone's
other unknowns (on the robust rotor LMI, p = 18: a quarter of the factor's flops and
more than half of its unknowns).  The Schur complement has a closed form.  With
:math:`T = \begin{bmatrix}T_{11}&T_{12}\\T_{21}&T_{22}\end{bmatrix}`,
:math:`K = T_{11}^{-1}T_{12}`, :math:`S = T_{22} - T_{21}K` and the congruence
:math:`T = M^TDM`, :math:`M = \begin{bmatrix}I&K\\0&I\end{bmatrix}`,
:math:`D = \operatorname{diag}(T_{11}, S)`,

.. math::

    \operatorname{tr}(T\Delta T\Delta) = \operatorname{tr}(D\Phi D\Phi),\quad
    \Phi = M\Delta M^T,\quad \Phi_{11} = \Delta_{11} + (\text{terms in }\Delta_{12},\Delta_{22}),

and :math:`\Delta_{11}` (the slack's direction) is free, so the minimum over it -- the
Schur complement -- sets :math:`\Phi_{11} = 0`:

.. math::

    \min_{\Delta_{11}}\operatorname{tr}(T\Delta T\Delta)
      = 2\operatorname{tr}\big(T_{11}(\Delta_{12} + K\Delta_{22})\,S\,(\Delta_{12} + K\Delta_{22})^T\big)
      + \operatorname{tr}(S\Delta_{22}S\Delta_{22}).

That is the normal-matrix contribution of the same cone with the slack block removed, the
off-diagonal block :math:`B + KN` and the block-diagonal scaling D (no cross terms between
the off-diagonal and the diagonal block: their traces vanish under a block-diagonal
scaling).  :mod:`lmi.backends.structured` forms it with its term method (the terms of N
enter the off-diagonal block premultiplied by K, which changes every iteration).  The
slack itself is recovered after the reduced solve: with P the (diagonal, in svec order)
map from W's scalars to the svec of :math:`\Delta_{11}`,

.. math::

    H_{WW}^{-1}y = P^{-1}\operatorname{svec}\big(T_{11}^{-1}\operatorname{smat}(P^{-T}y)T_{11}^{-1}\big),\qquad
    H_{vW}x_W = \mathcal A_v^T\operatorname{svec}\Big(T\begin{bmatrix}X_W&0\\0&0\end{bmatrix}T\Big),

    x_W = H_{WW}^{-1}(r_W - H_{Wv}x_v),\qquad
    (H_{vv} - H_{vW}H_{WW}^{-1}H_{Wv})\,x_v = r_v - H_{vW}H_{WW}^{-1}r_W,

with :math:`\mathcal A_v` the cone's rows of the constraint matrix on the other unknowns.
All of it is batched over the cones of a group (small dense products), with two sparse
products per right-hand side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from lmi.backends.sparse_clarabel import svec_pattern

__all__ = ["Reduction", "reduction", "SlackCones", "slack_cones"]


def _smat(v: np.ndarray, pattern, d: int) -> np.ndarray:
    row, col, w = pattern
    M = np.zeros(v.shape[:-1] + (d, d))
    M[..., row, col] = v * w
    M[..., col, row] = v * w
    return M


def _svec(M: np.ndarray, pattern) -> np.ndarray:
    row, col, w = pattern
    return M[..., row, col] / w


@dataclass(frozen=True)
class Reduction:
    """The per-iteration quantities of the module docstring for a group of cones (stacked)."""

    T: np.ndarray  # (E, d, d) the cones' scalings
    D: np.ndarray  # (E, d, d) diag(T11, S)
    K: np.ndarray  # (E, p, q) T11^{-1} T12
    T11inv: np.ndarray  # (E, p, p)


def reduction(T: np.ndarray, p: int) -> Reduction:
    """K, S and D of the module docstring from the stacked scalings T (E, d, d) and the slack size p."""
    T11, T12, T22 = T[:, :p, :p], T[:, :p, p:], T[:, p:, p:]
    T11inv = np.linalg.inv(T11)
    T11inv = 0.5 * (T11inv + np.swapaxes(T11inv, 1, 2))
    K = T11inv @ T12
    S = T22 - np.swapaxes(T12, 1, 2) @ K
    D = np.zeros_like(T)
    D[:, :p, :p] = T11
    D[:, p:, p:] = 0.5 * (S + np.swapaxes(S, 1, 2))
    return Reduction(T, D, K, T11inv)


@dataclass(frozen=True)
class SlackCones:
    """What the solves need of one group of cones with an eliminated slack.

    ``wcols[e, j]``: the unknown (column of the conic form) whose coefficient sits at svec
    position j of cone e's slack block, ``beta[e, j]`` that coefficient (P of the module
    docstring); ``A``: the cones' rows (svec order, stacked) on the other unknowns, the
    slack columns removed; ``AT`` its transpose.
    """

    p: int
    d: int
    wcols: np.ndarray
    beta: np.ndarray
    A: sp.csr_matrix
    AT: sp.csr_matrix

    def slack_solve(self, red: Reduction, r: np.ndarray) -> np.ndarray:
        """:math:`H_{WW}^{-1}r_W`, as svec coordinates of :math:`X_W` per cone (E, t_p)."""
        pat = svec_pattern(self.p)
        M = _smat(r[self.wcols] / self.beta, pat, self.p)
        return _svec(red.T11inv @ M @ red.T11inv, pat)

    def coupling(self, red: Reduction, xw_svec: np.ndarray) -> np.ndarray:
        r""":math:`H_{vW}x_W` (length n; zero on the slack unknowns) from svec(X_W) per cone."""
        p = self.p
        X = _smat(xw_svec, svec_pattern(p), p)
        Y = red.T[:, :, :p] @ X @ red.T[:, :p, :]
        return self.AT @ _svec(Y, svec_pattern(self.d)).ravel()

    def back(self, red: Reduction, x: np.ndarray) -> np.ndarray:
        r""":math:`H_{WW}^{-1}H_{Wv}x_v` as svec coordinates per cone, from the other unknowns x."""
        p, d = self.p, self.d
        delta = _smat((self.A @ x).reshape(self.wcols.shape[0], -1), svec_pattern(d), d)
        M = red.T[:, :p, :] @ delta @ red.T[:, :, :p]
        return _svec(red.T11inv @ M @ red.T11inv, svec_pattern(p))

    def scatter(self, x: np.ndarray, xw_svec: np.ndarray) -> None:
        """Write the slack unknowns from svec coordinates: :math:`x_W = P^{-1}\\,\\mathrm{svec}`."""
        x[self.wcols] = xw_svec / self.beta


def slack_cones(A_rows: list[sp.csr_matrix], slack_columns: list[np.ndarray], p: int, d: int) -> SlackCones:
    """Build :class:`SlackCones` from each cone's rows of the constraint matrix (svec order)
    and the columns of its slack's scalars.

    Raises
    ------
    RuntimeError
        A cone's slack block is not a scaled copy of the slack (one coefficient per scalar,
        nothing else in the block, the slack nowhere else in the cone): the planner's
        eligibility test (``lmi.backends.structured._eliminable``) and the conic form disagree.
    """
    tp = p * (p + 1) // 2
    wcols = np.zeros((len(A_rows), tp), dtype=np.int64)
    beta = np.zeros((len(A_rows), tp))
    kept = []
    for e, (rows, cols) in enumerate(zip(A_rows, slack_columns)):
        rows = sp.csr_matrix(rows)
        on = rows[:, cols].toarray()
        if cols.size != tp or np.count_nonzero(on[tp:]) or np.any(np.count_nonzero(on[:tp], axis=0) != 1) \
                or np.any(np.count_nonzero(on[:tp], axis=1) != 1):
            raise RuntimeError("internal: slack block is not a scaled copy of the slack variable")
        pos, s = np.nonzero(on[:tp])
        wcols[e, pos] = cols[s]
        beta[e, pos] = on[pos, s]
        other = rows.copy()
        other.data[np.isin(other.indices, cols)] = 0.0
        other.eliminate_zeros()
        if other[:tp].nnz:
            raise RuntimeError("internal: slack block holds other unknowns besides the slack")
        kept.append(other)
    A = sp.vstack(kept, format="csr")
    return SlackCones(p, d, wcols, beta, A, sp.csr_matrix(A.T))
