r"""Discrete periodic Lyapunov equations (DPLEs).

Forward (reachability) and reverse (observability) equations of period N, with all
indices mod N (DESIGN.md: :math:`\sigma X_k = X_{k+1 \bmod N}`):

.. math::

    S_{k+1} = A_k S_k A_k^T + G_k \quad\text{(forward)}, \qquad
    P_k = A_k^T P_{k+1} A_k + Q_k \quad\text{(reverse)}, \qquad k = 0, \dots, N-1.

Both have a unique solution iff no two multipliers (eigenvalues of the monodromy
:math:`\Phi = A_{N-1}\cdots A_0`) satisfy :math:`\mu_i\mu_j = 1`; it is positive
semidefinite when the system is stable and G (Q) is.

Two methods:

* ``"generator"`` (Varga & Pieters, CACSD 1996; Brillante et al. 2015, Appendix): one discrete
  Lyapunov equation for the periodic generator :math:`S_0 = \Phi S_0\Phi^T + W`, with
  the forcing :math:`W = \sum_j \Phi(N, j+1) G_j \Phi(N, j+1)^T` accumulated by the
  recursion itself, then the forward recursion.  Cost :math:`O(N n^3)`.  Forming
  :math:`\Phi` is the weak point: when the factors are large but their product is small,
  the product has an absolute error :math:`\varepsilon\prod_k\|A_k\|` and the last
  (wrap-around) equation is then solved to few digits.
* ``"cyclic"``: the cyclic block-bidiagonal system
  :math:`s_{k+1} - M_k s_k = g_k` in symmetric-packed coordinates
  (:math:`s_k = \operatorname{svec} S_k`, :math:`d = n(n+1)/2`, :math:`M_k` the packed
  :math:`A_k \otimes A_k`) is solved by sequential orthogonal (Householder QR)
  elimination of the periodic two-point boundary-value structure -- the structured QR
  of bordered almost block diagonal systems (Wright, SIAM J. Sci. Comput. 15, 1994;
  Granat, Kågström & Kressner, BIT 47, 2007).  No product of the :math:`A_k` is formed.
  Cost :math:`O(N d^3) = O(N n^6)` flops, memory :math:`O(N d^2)` (three d-by-d blocks per
  step).
* ``"auto"`` (default): generator, and the cyclic method when the generator's residual
  check fails and the cyclic method fits in :data:`CYCLIC_MEMORY_LIMIT` bytes.

Every solve is checked: the relative residual of each of the N equations (a normwise
backward error, see :func:`forward_residuals`) and the symmetry of the result; a result
above the tolerance, or one that is not finite, raises
:class:`~periodic.errors.SelfCheckError`.  A monodromy with a (numerically) reciprocal
pair of multipliers raises :class:`SingularLyapunovError` before any solve.

Accuracy.  A small residual bounds the backward error of each equation, not the
forward error.  Where a large factor cancels (:math:`\|A_k\|^2\|S_k\| \gg \|S_{k+1}\|`),
the rounding error :math:`\varepsilon\|S_k\|` of any stored :math:`S_k` reaches
:math:`S_{k+1}` amplified by :math:`\|A_k\|^2`, whichever method produced it.  On
such problems the cyclic method returns a solution that satisfies every equation
(the generator's wrap-around equation k = N-1 may not), but neither is accurate in
the forward sense; on moderately scaled factors the generator's forward error is the
smaller of the two, which is why ``"auto"`` tries it first.  Factored (square-root)
solvers would be the remedy and are not implemented.

Measured (2-core machine, n = 44, N = 28): generator about 0.02 s, cyclic 10-30 s and
0.64 GB.

The reverse equation is the forward equation of the time-reversed, transposed data
:math:`A'_j = A_{N-1-j}^T`, :math:`G'_j = Q_{N-1-j}`, whose solution is
:math:`P_k = S'_{(N-k) \bmod N}`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack

from periodic.errors import InvalidArgumentError, NumericalError, SelfCheckError
from periodic.linalg.reduction import pencil_log_eigenvalues
from periodic.validation import boolean

__all__ = [
    "periodic_lyapunov_forward",
    "periodic_lyapunov_reverse",
    "forward_residuals",
    "LyapunovReport",
    "SingularLyapunovError",
    "CYCLIC_MEMORY_LIMIT",
    "RECIPROCAL_TOL",
]

_METHODS = ("auto", "generator", "cyclic")
_EPS = np.finfo(float).eps

#: Largest memory (bytes) that ``method="auto"`` lets the cyclic fallback use
#: (about 24 N n^4 bytes; n = 44, N = 28 needs 0.64 GB).
CYCLIC_MEMORY_LIMIT = 2**30

#: Multiplier pairs with :math:`|\mu_i\mu_j - 1|` below this are treated as reciprocal.
#: The computed multipliers of a defective monodromy are only accurate to about
#: :math:`\sqrt\varepsilon`, so closer pairs cannot be told apart from exact ones.
RECIPROCAL_TOL = float(np.sqrt(_EPS))


class SingularLyapunovError(NumericalError):
    """The DPLE has no unique solution: two multipliers satisfy :math:`\\mu_i\\mu_j = 1`."""


@dataclass(frozen=True)
class LyapunovReport:
    """How a DPLE was solved and how well.

    Attributes
    ----------
    method : {"generator", "cyclic"}
        The method that produced the returned solution.
    residuals : ndarray, shape (N,)
        Relative residual of equation k (see :func:`forward_residuals`; for the reverse
        equation, of :math:`P_k = A_k^TP_{k+1}A_k + Q_k`).
    asymmetry : float
        :math:`\\max_k\\|X_k - X_k^T\\|_F / \\|X_k\\|_F` of the raw solution, before the
        returned solution was symmetrized.
    tol : float
        The tolerance the residuals and the asymmetry were checked against.
    fallback : str or None
        Why ``method="auto"`` abandoned the generator method, if it did.
    """

    method: str
    residuals: np.ndarray
    asymmetry: float
    tol: float
    fallback: str | None = None

    @property
    def max_residual(self) -> float:
        """The largest of the N relative residuals."""
        return float(np.max(self.residuals, initial=0.0))


# -- validation -----------------------------------------------------------------------


def _real_stack(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError(name, f"cannot be read as an array ({exc})") from None
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise InvalidArgumentError(name, "must be a numeric array")
    if np.iscomplexobj(arr):
        raise InvalidArgumentError(name, "must be real")
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
        raise InvalidArgumentError(name, f"must have shape (N, n, n), got {arr.shape}")
    if arr.shape[0] < 1:
        raise InvalidArgumentError(name, "the period N must be at least 1")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return arr


def _validate(A, G, a_name: str, g_name: str, method: str, tol: float) -> tuple[np.ndarray, np.ndarray]:
    if method not in _METHODS:
        raise InvalidArgumentError("method", f"must be one of {_METHODS}, got {method!r}")
    try:
        tol_ok = float(tol) > 0
    except (TypeError, ValueError):
        tol_ok = False
    if not tol_ok:
        raise InvalidArgumentError("tol", f"must be a positive number, got {tol!r}")
    A = _real_stack(a_name, A)
    G = _real_stack(g_name, G)
    if G.shape != A.shape:
        raise InvalidArgumentError(g_name, f"must have the shape of {a_name} {A.shape}, got {G.shape}")
    scale = np.max(np.abs(G), axis=(1, 2), initial=0.0)
    skew = np.max(np.abs(G - G.transpose(0, 2, 1)), axis=(1, 2), initial=0.0)
    bad = np.flatnonzero(skew > 1e-8 * scale)
    if bad.size:
        raise InvalidArgumentError(g_name, f"must be symmetric; {g_name}[{bad[0]}] is not")
    return A, 0.5 * (G + G.transpose(0, 2, 1))


# -- checks ---------------------------------------------------------------------------


def forward_residuals(A: np.ndarray, G: np.ndarray, S: np.ndarray) -> np.ndarray:
    r"""Relative residual of each equation :math:`S_{k+1} = A_kS_kA_k^T + G_k`.

    .. math::

        r_k = \frac{\|S_{k+1} - A_kS_kA_k^T - G_k\|_F}
                   {\|S_{k+1}\|_F + \|A_k\|_F^2\|S_k\|_F + \|G_k\|_F}

    A backward-stable evaluation of equation k gives :math:`r_k = O(n\varepsilon)`,
    whatever the conditioning of the problem; a small :math:`r_k` therefore bounds the
    backward error, not the forward error (module docstring, "Accuracy").

    Parameters
    ----------
    A, G, S : ndarray, shape (N, n, n)
        Data and a candidate solution.

    Returns
    -------
    ndarray, shape (N,)
        :math:`r_0, \dots, r_{N-1}`; 0 for an equation whose terms are all 0, ``inf``
        where S is not finite.
    """
    S_next = np.roll(S, -1, axis=0)
    with np.errstate(over="ignore", invalid="ignore"):
        R = S_next - A @ S @ A.transpose(0, 2, 1) - G
        fro = lambda X: np.linalg.norm(X, axis=(1, 2))  # noqa: E731
        denom = fro(S_next) + fro(A) ** 2 * fro(S) + fro(G)
        num = fro(R)
        res = np.divide(num, denom, out=np.zeros_like(num), where=denom > 0)
    finite = np.isfinite(num) & np.isfinite(denom)
    return np.where(finite, res, np.inf)


def _check_reciprocal(A: np.ndarray) -> None:
    # The orthogonal pencil reduction (no product formed) is accurate enough to detect
    # reciprocal pairs and, at n = 44, N = 28, costs 0.01 s against 0.45 s for the
    # periodic Schur form behind ``floquet``; DPLEs are solved inside optimization loops.
    logs = pencil_log_eigenvalues(A)
    with np.errstate(over="ignore", invalid="ignore"):
        gap = np.abs(np.expm1(logs[:, None] + logs[None, :]))
    gap = np.where(np.isnan(gap), np.inf, gap)
    i, j = np.unravel_index(np.argmin(gap), gap.shape)
    if gap[i, j] <= RECIPROCAL_TOL:
        mu = np.exp(logs)
        raise SingularLyapunovError(
            f"no unique solution: the multipliers {mu[i]:.6g} and {mu[j]:.6g} are reciprocal "
            f"(|mu_i mu_j - 1| = {gap[i, j]:.2e} <= {RECIPROCAL_TOL:.1e})"
        )


# -- generator method -----------------------------------------------------------------


def _generator(A: np.ndarray, G: np.ndarray) -> np.ndarray:
    N, n, _ = A.shape
    Phi = np.eye(n)
    W = np.zeros((n, n))
    for k in range(N):
        W = A[k] @ W @ A[k].T + G[k]
        Phi = A[k] @ Phi
    if not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(W))):
        raise NumericalError("generator method: the monodromy or its forcing overflowed")
    try:
        # scipy's orientation: Phi X Phi^H - X + W = 0.  Its ill-conditioning warning is
        # silenced: every solution is residual-checked (_checked), and "auto" then falls
        # back to the cyclic method.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            S0 = sla.solve_discrete_lyapunov(Phi, W)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise NumericalError(f"generator method: the Lyapunov equation of the monodromy failed ({exc})") from None
    S = np.empty((N, n, n))
    S[0] = S0
    for k in range(N - 1):
        S[k + 1] = A[k] @ S[k] @ A[k].T + G[k]
    return S


# -- cyclic method --------------------------------------------------------------------


class _Packing:
    r"""Symmetric packing :math:`\operatorname{svec}`: upper triangle, off-diagonals times √2.

    The √2 makes :math:`\|\operatorname{svec} S\|_2 = \|S\|_F`, so the packed congruence
    has the conditioning of :math:`A\otimes A` on symmetric matrices.
    """

    def __init__(self, n: int):
        self.n = n
        self.i, self.j = np.triu_indices(n)
        self.c = np.where(self.i == self.j, 1.0, np.sqrt(2.0))

    @property
    def d(self) -> int:
        return self.i.size

    def pack(self, S: np.ndarray) -> np.ndarray:
        return self.c * S[..., self.i, self.j]

    def unpack(self, s: np.ndarray) -> np.ndarray:
        S = np.zeros(s.shape[:-1] + (self.n, self.n))
        S[..., self.i, self.j] = s / self.c
        S[..., self.j, self.i] = s / self.c
        return S

    def congruence(self, A: np.ndarray) -> np.ndarray:
        r"""M with :math:`\operatorname{svec}(ASA^T) = M\operatorname{svec}(S)` for symmetric S."""
        Ai, Aj = A[self.i], A[self.j]
        k, l = self.i, self.j
        M = Ai[:, k] * Aj[:, l] + Ai[:, l] * Aj[:, k]
        M[:, k == l] *= 0.5
        return self.c[:, None] * M / self.c[None, :]


def _cyclic_bytes(N: int, n: int) -> int:
    d = n * (n + 1) // 2
    return 8 * (3 * max(N - 1, 0) * d * d + 6 * d * d)


def _cyclic(A: np.ndarray, G: np.ndarray) -> np.ndarray:
    r"""Structured QR solution of :math:`s_{k+1} - M_k s_k = g_k` (k mod N).

    Unknowns :math:`x_k = s_k`.  The carried block row starts as the wrap-around
    equation :math:`x_0 - M_{N-1}x_{N-1} = g_{N-1}`, i.e. :math:`C x_k + E x_{N-1} = r`
    with k = 0.  Step k stacks it on equation k, :math:`-M_k x_k + x_{k+1} = g_k`, and
    a Householder QR of :math:`[C; -M_k]` splits the pair into a finished row
    :math:`R_k x_k + F_k x_{k+1} + H_k x_{N-1} = t_k` and the next carried row in
    :math:`(x_{k+1}, x_{N-1})`.  After N-1 steps the carried row is a d-by-d system for
    :math:`x_{N-1}`; back substitution gives the others.  Each block row is first scaled
    to unit size, :math:`1/\max(1, \|M_k\|_F)`, so that rows of very different
    magnitude are eliminated on an equal footing.
    """
    N, n, _ = A.shape
    pk = _Packing(n)
    d = pk.d
    g = pk.pack(G)

    def scaled_row(k):
        M = pk.congruence(A[k])
        w = 1.0 / max(1.0, float(np.linalg.norm(M)))
        return w * M, w

    # Work arrays (Fortran order, reused): Z = [C; -M_k] and rest = [E 0 r; 0 I g].
    Z = np.empty((2 * d, d), order="F")
    rest = np.zeros((2 * d, 2 * d + 1), order="F")
    M, w = scaled_row(N - 1)
    C, E, r = w * np.eye(d), -M, w * g[N - 1]
    R = np.empty((N - 1, d, d))
    F = np.empty_like(R)
    H = np.empty_like(R)
    t = np.empty((N - 1, d))
    lwork = (2 * d + 1) * 64
    for k in range(N - 1):
        M, w = scaled_row(k)
        Z[:d] = C
        Z[d:] = -M
        rest[:d, :d] = E
        rest[:d, 2 * d] = r
        rest[:d, d : 2 * d] = 0.0
        rest[d:] = 0.0
        rest[d:, d : 2 * d][np.diag_indices(d)] = w
        rest[d:, 2 * d] = w * g[k]
        (qr, tau), _ = sla.qr(Z, mode="raw", overwrite_a=True, check_finite=False)
        rest, _, info = lapack.dormqr("L", "T", qr, tau, rest, lwork=lwork, overwrite_c=1)
        if info != 0:
            raise NumericalError(f"cyclic method: LAPACK dormqr failed (info={info})")
        R[k] = np.triu(qr[:d, :d])
        H[k], F[k], t[k] = rest[:d, :d], rest[:d, d : 2 * d], rest[:d, 2 * d]
        C, E, r = rest[d:, d : 2 * d], rest[d:, :d], rest[d:, 2 * d]
    # The carried row now involves x_{N-1} twice (or, for N = 1, x_0 = x_{N-1}).
    Qf, Rf = np.linalg.qr(C + E)
    if np.any(np.diag(Rf) == 0.0):
        raise SingularLyapunovError("cyclic method: the periodic system is singular (reciprocal multipliers)")
    x = np.empty((N, d))
    x[N - 1] = sla.solve_triangular(Rf, Qf.T @ r, check_finite=False)
    for k in range(N - 2, -1, -1):
        x[k] = sla.solve_triangular(R[k], t[k] - F[k] @ x[k + 1] - H[k] @ x[N - 1], check_finite=False)
    return pk.unpack(x)


# -- drivers --------------------------------------------------------------------------


def _asymmetry(S: np.ndarray) -> float:
    norms = np.linalg.norm(S, axis=(1, 2))
    skew = np.linalg.norm(S - S.transpose(0, 2, 1), axis=(1, 2))
    return float(np.max(np.divide(skew, norms, out=np.zeros_like(skew), where=norms > 0), initial=0.0))


def _checked(A, G, S, method, tol, fallback=None) -> tuple[np.ndarray, LyapunovReport]:
    asym = _asymmetry(S)
    S = 0.5 * (S + S.transpose(0, 2, 1))
    res = forward_residuals(A, G, S)
    res.setflags(write=False)
    return S, LyapunovReport(method, res, asym, float(tol), fallback)


def _inaccurate(report: LyapunovReport) -> str | None:
    if not np.all(np.isfinite(report.residuals)) or report.max_residual > report.tol:
        k = int(np.argmax(report.residuals))
        return f"{report.method}: relative residual {report.residuals[k]:.2e} of equation k={k} > tol={report.tol:.1e}"
    if report.asymmetry > report.tol:
        return f"{report.method}: asymmetry {report.asymmetry:.2e} > tol={report.tol:.1e}"
    return None


def _attempt(solver, name: str, A, G, tol: float, fallback: str | None = None):
    """Run one method and check it.  Overflow is caught by the checks, hence no warnings."""
    with np.errstate(over="ignore", invalid="ignore"):
        S, report = _checked(A, G, solver(A, G), name, tol, fallback)
    return S, report, _inaccurate(report)


def _solve_forward(A, G, method: str, tol: float, screen: bool = True) -> tuple[np.ndarray, LyapunovReport]:
    N, n, _ = A.shape
    if n == 0:
        return _checked(A, G, np.zeros_like(G), "generator" if method == "auto" else method, tol)
    if screen:
        _check_reciprocal(A)
    fallback = None
    if method in ("auto", "generator"):
        try:
            S, report, fallback = _attempt(_generator, "generator", A, G, tol)
        except NumericalError as exc:
            if method == "generator":
                raise
            fallback = str(exc)
        if fallback is None:
            return S, report
        if method == "generator":
            raise SelfCheckError(fallback)
        if _cyclic_bytes(N, n) > CYCLIC_MEMORY_LIMIT:
            raise SelfCheckError(
                f"{fallback}; the cyclic fallback would need {_cyclic_bytes(N, n) / 1e9:.2f} GB "
                f"(CYCLIC_MEMORY_LIMIT = {CYCLIC_MEMORY_LIMIT / 1e9:.2f} GB)"
            )
    S, report, problem = _attempt(_cyclic, "cyclic", A, G, tol, fallback)
    if problem is not None:
        raise SelfCheckError(problem if fallback is None else f"{fallback}; then {problem}")
    return S, report


def periodic_lyapunov_forward(
    A, G, *, method: str = "auto", tol: float = 1e-10, return_info: bool = False, screen: bool = True
) -> np.ndarray | tuple[np.ndarray, LyapunovReport]:
    r"""Solve the forward (reachability) DPLE :math:`\sigma S = A S A^T + G`.

    .. math::

        S_{k+1 \bmod N} = A_k S_k A_k^T + G_k, \qquad k = 0, \dots, N-1 .

    With :math:`G_k = B_kB_k^T` and a stable system, :math:`S_k` is the reachability
    (controllability) gramian at time k: the steady-state covariance of :math:`x_k`
    under unit white noise.

    Parameters
    ----------
    A : array_like, shape (N, n, n)
        :math:`A_0, \dots, A_{N-1}`.
    G : array_like, shape (N, n, n)
        Symmetric forcing :math:`G_0, \dots, G_{N-1}`.
    method : {"auto", "generator", "cyclic"}
        See the module docstring.  ``"auto"`` tries the generator and falls back to
        the cyclic method when a residual exceeds ``tol``.
    tol : float
        Bound on every relative residual (:func:`forward_residuals`) and on the
        asymmetry of the raw solution; ``numpy.inf`` only reports.
    return_info : bool
        Also return a :class:`LyapunovReport`.
    screen : bool
        Refuse a pair of reciprocal multipliers before solving (default; one periodic pencil
        reduction).  ``False`` skips it for a caller that knows A to be stable (a certified
        contraction, as inside the exact SOF step of :mod:`lmi.design.sof_exact_step`): the
        residual check still rejects an inaccurate solution.

    Returns
    -------
    S : ndarray, shape (N, n, n)
        :math:`S_0, \dots, S_{N-1}`, symmetric.
    report : LyapunovReport
        Only with ``return_info=True``.

    Raises
    ------
    InvalidArgumentError
        Malformed ``A``/``G`` (shape, NaN/inf, non-square, non-symmetric G), ``method``
        or ``tol``.
    SingularLyapunovError
        A pair of multipliers with :math:`\mu_i\mu_j = 1` (to :data:`RECIPROCAL_TOL`).
    SelfCheckError
        No method reached ``tol``.

    References
    ----------
    A. Varga, S. Pieters, "A computational approach for optimal periodic output feedback
    control", IEEE CACSD 1996.  R. Granat, B. Kågström, D. Kressner, "Computing periodic
    deflating subspaces associated with a specified set of eigenvalues", BIT 47, 2007.

    Examples
    --------
    >>> import numpy as np
    >>> A = np.array([[[0.5]], [[1.2]]]); G = np.array([[[1.0]], [[2.0]]])
    >>> S = periodic_lyapunov_forward(A, G)
    >>> bool(np.isclose(S[1, 0, 0], 0.25 * S[0, 0, 0] + 1.0))
    True
    """
    A, G = _validate(A, G, "A", "G", method, tol)
    S, report = _solve_forward(A, G, method, tol, boolean("screen", screen))
    return (S, report) if return_info else S


def periodic_lyapunov_reverse(
    A, Q, *, method: str = "auto", tol: float = 1e-10, return_info: bool = False, screen: bool = True
) -> np.ndarray | tuple[np.ndarray, LyapunovReport]:
    r"""Solve the reverse (observability) DPLE :math:`P = A^T \sigma P A + Q`.

    .. math::

        P_k = A_k^T P_{k+1 \bmod N} A_k + Q_k, \qquad k = 0, \dots, N-1 .

    With :math:`Q_k = C_k^TC_k` and a stable system, :math:`P_k` is the observability
    gramian at time k.  Solved as the forward equation of the time-reversed data
    :math:`A'_j = A_{N-1-j}^T`, :math:`G'_j = Q_{N-1-j}` (module docstring).

    Parameters
    ----------
    A : array_like, shape (N, n, n)
    Q : array_like, shape (N, n, n)
        Symmetric.
    method, tol, return_info, screen
        As in :func:`periodic_lyapunov_forward`; the report's residual k refers to
        equation k above.

    Returns
    -------
    P : ndarray, shape (N, n, n)
    report : LyapunovReport
        Only with ``return_info=True``.

    Raises
    ------
    InvalidArgumentError, SingularLyapunovError, SelfCheckError
        As in :func:`periodic_lyapunov_forward` (naming ``A`` or ``Q``).
    """
    A, Q = _validate(A, Q, "A", "Q", method, tol)
    N = A.shape[0]
    S, report = _solve_forward(A[::-1].transpose(0, 2, 1).copy(), Q[::-1].copy(), method, tol, boolean("screen", screen))
    P = S[(N - np.arange(N)) % N]
    residuals = report.residuals[::-1].copy()
    residuals.setflags(write=False)
    report = LyapunovReport(report.method, residuals, report.asymmetry, report.tol, report.fallback)
    return (P, report) if return_info else P
