r"""Orthogonal reduction of a periodic (lifted) pencil to a single pencil.

A periodic relation chain

.. math::

    L_k z_k = M_k z_{k+1}, \qquad k = 0, \dots, K-1,

describes the formal product :math:`\Pi = M_{K-1}^{-1}L_{K-1}\cdots M_0^{-1}L_0`
without inverting or multiplying anything.  Eliminating :math:`z_1, \dots, z_{K-1}`
one at a time with orthogonal (QR) transformations leaves one relation
:math:`\hat L z_0 = \hat M z_K` whose generalized eigenvalues are the eigenvalues of
:math:`\Pi` (Varga & Van Dooren, "Computing the zeros of periodic descriptor systems",
Systems & Control Letters 50, 2003; the "fast reduction" of the lifted pencil).

Every step is an orthogonal transformation of the stacked relations, so the result is
backward stable factor by factor: no product of the factors is ever formed, and small
eigenvalues of a product whose eigenvalues span many orders of magnitude keep their
relative accuracy when the factors themselves are well conditioned.

To avoid overflow/underflow over long chains, the pair is renormalized at every step
and the logarithm of the accumulated scale is returned separately.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["ReducedPencil", "reduce_periodic_pencil", "pencil_log_eigenvalues"]


@dataclass(frozen=True)
class ReducedPencil:
    r"""Result of :func:`reduce_periodic_pencil`: :math:`\hat L z_0 = e^{-s}\,\hat M z_K`.

    Attributes
    ----------
    L, M : ndarray, shape (..., d, d)
        The reduced pair.  The eigenvalues of the formal product are
        :math:`e^{s}\,\lambda(\hat L, \hat M)` -- mind the scale when selecting
        eigenvalues inside the unit circle (e.g. in an ordered QZ).
    log_scale : ndarray, shape (...)
        The accumulated logarithmic scale :math:`s`.
    """

    L: np.ndarray
    M: np.ndarray
    log_scale: np.ndarray


def reduce_periodic_pencil(L, M=None) -> ReducedPencil:
    r"""Reduce the chain :math:`L_k z_k = M_k z_{k+1}` (k = 0..K-1) to one pencil.

    Parameters
    ----------
    L : ndarray, shape (..., K, d, d)
        The factors :math:`L_k`; leading batch dimensions are reduced independently.
    M : ndarray, shape (..., K, d, d), optional
        The factors :math:`M_k`; ``None`` means identities (a plain matrix product
        :math:`L_{K-1}\cdots L_0`).

    Returns
    -------
    ReducedPencil
        With :math:`\hat L z_0 = e^{-s}\hat M z_K`.

    Notes
    -----
    Step k eliminates :math:`z_k` from :math:`\hat L z_0 = \hat M z_k` and
    :math:`L_k z_k = M_k z_{k+1}`: with the QR factorization
    :math:`Q^T [\hat M; -L_k] = [R; 0]`, the last d rows of
    :math:`Q^T[\hat L;\ 0]\,z_0 = Q^T[0;\ M_k]\,z_{k+1}` hold the new pair.
    """
    L = np.asarray(L, dtype=float)
    if L.ndim < 3 or L.shape[-1] != L.shape[-2]:
        raise ValueError(f"L must have shape (..., K, d, d), got {L.shape}")
    d = L.shape[-1]
    K = L.shape[-3]
    batch = L.shape[:-3]
    if M is not None:
        M = np.asarray(M, dtype=float)
        if M.shape != L.shape:
            raise ValueError(f"M must have the shape of L {L.shape}, got {M.shape}")
    eye = np.broadcast_to(np.eye(d), batch + (d, d))
    Lhat = L[..., 0, :, :].copy()
    Mhat = (M[..., 0, :, :] if M is not None else eye).copy()
    log_scale = np.zeros(batch)
    for k in range(1, K):
        Mk = M[..., k, :, :] if M is not None else eye
        stacked = np.concatenate([Mhat, -L[..., k, :, :]], axis=-2)
        Q, _ = np.linalg.qr(stacked, mode="complete")
        Qt_low = np.swapaxes(Q, -1, -2)[..., d:, :]
        Lhat = Qt_low[..., :, :d] @ Lhat
        Mhat = Qt_low[..., :, d:] @ Mk
        # Renormalize so that the pair stays O(1); the scale goes to log_scale.
        sL = np.linalg.norm(Lhat, axis=(-2, -1))
        sM = np.linalg.norm(Mhat, axis=(-2, -1))
        sL = np.where(sL > 0, sL, 1.0)
        sM = np.where(sM > 0, sM, 1.0)
        Lhat = Lhat / sL[..., None, None]
        Mhat = Mhat / sM[..., None, None]
        log_scale = log_scale + np.log(sL) - np.log(sM)
    return ReducedPencil(Lhat, Mhat, log_scale)


def pencil_log_eigenvalues(factors, M=None) -> np.ndarray:
    r"""Complex logarithms of the eigenvalues of a periodic product, without forming it.

    Fast path: the product is first collapsed to one pencil (:func:`reduce_periodic_pencil`,
    batched, also for formal products with ``M``) whose generalized eigenvalues are
    computed by QZ.  It serves the stability checks inside the Lyapunov and Riccati
    solvers.  Floquet analysis (:func:`periodic.analysis.floquet.floquet`) uses the periodic Schur
    form instead (:func:`periodic.linalg.periodic_schur.periodic_log_eigenvalues`), which works on
    the factors themselves and is the reference for multipliers of very different sizes.

    Parameters
    ----------
    factors : ndarray, shape (K, d, d) or (B, K, d, d)
        :math:`L_0, \dots, L_{K-1}`; the product is :math:`L_{K-1}\cdots L_0`
        (or the formal product with ``M``, see :func:`reduce_periodic_pencil`).

    Returns
    -------
    ndarray, complex, shape (d,) or (B, d)
        :math:`\log\lambda_i` (principal branch; ``-inf`` real part for an exact zero
        eigenvalue), sorted by decreasing modulus.
    """
    red = reduce_periodic_pencil(factors, M)
    single = red.L.ndim == 2
    Ls = red.L[None] if single else red.L
    Ms = red.M[None] if single else red.M
    scales = np.atleast_1d(red.log_scale)
    out = np.empty(Ls.shape[:2], dtype=complex)
    for i in range(Ls.shape[0]):
        ab = sla.eigvals(Ls[i], Ms[i], homogeneous_eigvals=True)
        alpha, beta = ab[0], ab[1]
        with np.errstate(divide="ignore"):
            logs = np.log(alpha.astype(complex)) - np.log(beta.astype(complex)) + scales[i]
        # Wrap the imaginary part back to (-pi, pi].
        logs = logs.real + 1j * np.angle(np.exp(1j * logs.imag))
        order = np.argsort(-logs.real, kind="stable")
        out[i] = logs[order]
    return out[0] if single else out
