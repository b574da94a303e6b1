r"""Batched matrix exponential: scaling and squaring with the [13/13] Padé approximant.

N. J. Higham, "The scaling and squaring method for the matrix exponential revisited",
SIAM J. Matrix Anal. Appl. 26(4), 2005 (Algorithm 2.3 with m = 13): for
:math:`\|A/2^s\|_1 \le \theta_{13} = 5.37`, :math:`e^{A} = r_{13}(A/2^s)^{2^s}` with a
backward error below unit roundoff.  Each matrix of the batch gets its own s; all
products are batched NumPy/BLAS calls.  ``scipy.linalg.expm`` loops over a batch matrix by
matrix, which is one to two orders of magnitude slower for the thousands of small
exponentials of a Magnus integration.
"""

from __future__ import annotations

import numpy as np

__all__ = ["expm_batched"]

_B13 = (
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0, 1187353796428800.0,
    129060195264000.0, 10559470521600.0, 670442572800.0, 33522128640.0, 1323241920.0,
    40840800.0, 960960.0, 16380.0, 182.0, 1.0,
)
_THETA13 = 5.371920351148152


def expm_batched(A: np.ndarray) -> np.ndarray:
    """Matrix exponential of every matrix in ``A`` (shape (..., m, m))."""
    A = np.asarray(A, dtype=float)
    shape = A.shape
    m = shape[-1]
    X = A.reshape(-1, m, m)
    norm = np.max(np.abs(X).sum(axis=-2), axis=-1)
    with np.errstate(divide="ignore"):
        s = np.ceil(np.log2(norm / _THETA13))
    s = np.where(np.isfinite(s) & (s > 0), s, 0).astype(int)
    X = X / np.ldexp(1.0, s)[:, None, None]
    b = _B13
    eye = np.eye(m)
    X2 = X @ X
    X4 = X2 @ X2
    X6 = X4 @ X2
    U = X @ (X6 @ (b[13] * X6 + b[11] * X4 + b[9] * X2) + b[7] * X6 + b[5] * X4 + b[3] * X2 + b[1] * eye)
    V = X6 @ (b[12] * X6 + b[10] * X4 + b[8] * X2) + b[6] * X6 + b[4] * X4 + b[2] * X2 + b[0] * eye
    R = np.linalg.solve(V - U, V + U)
    for j in range(int(s.max(initial=0))):
        idx = np.nonzero(s > j)[0]
        R[idx] = R[idx] @ R[idx]
    return R.reshape(shape)
