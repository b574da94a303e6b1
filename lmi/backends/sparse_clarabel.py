r"""Direct assembly of an :class:`~lmi.problem.SDP` into Clarabel's sparse conic form.

Clarabel (Goulart & Chen, arXiv:2405.12762) solves

.. math::

    \min_x\; q^Tx \quad\text{s.t.}\quad Ax + s = b,\quad s \in \mathcal K,

here with :math:`\mathcal K` = nonnegative orthant (scalar inequalities and 1 x 1 LMIs)
× one ``PSDTriangleConeT(d)`` per LMI of size d.  An LMI
:math:`\mathcal F(x) = F_0 + \sum_i x_iF_i \succeq 0` becomes :math:`s = \operatorname{svec}
\mathcal F(x)`, i.e. :math:`b = \operatorname{svec}F_0` and
:math:`A_{:,i} = -\operatorname{svec}F_i`, with Clarabel's scaled svec: the **upper
triangle, column by column**, :math:`(0,0),(0,1),(1,1),(0,2),\dots`, off-diagonal entries
multiplied by :math:`\sqrt2` (so :math:`\langle \operatorname{svec}X, \operatorname{svec}Y
\rangle = \operatorname{tr}XY`).

Unknowns: a symmetric variable contributes its upper triangle column by column (the
same order, unscaled), a full one its column-major vectorization.  A term
:math:`sL\,\mathrm{op}(V)R` contributes :math:`s(R^T\otimes L)\Pi` to
:math:`\operatorname{vec}\mathcal F` (:math:`\Pi` maps the scalars of V to
:math:`\operatorname{vec}\mathrm{op}(V)`); identities are kept sparse, so a term such as
:math:`A_kX_k` costs :math:`n^3` nonzeros, not :math:`n^4`.

Why assemble by hand: the data go to Clarabel without cvxpy's canonicalization (which
copies every ``L @ V @ R`` through its coefficient tensors and, on the naive n = 20
cyclic problem, peaks at 2.5 GB), the compile step is milliseconds to seconds, and the
same :class:`~lmi.problem.SDP` stays inspectable.  ``benchmarks/lmi.py`` measures it
against the cvxpy path on the same formulation.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import clarabel
import numpy as np
import scipy.sparse as sp

from lmi.problem import SDP, LMI, Affine, Term, Variable

__all__ = ["ConicForm", "compile_sdp", "solve_conic", "ConicRun"]

_SQRT2 = math.sqrt(2.0)


def _triangle(d: int) -> tuple[np.ndarray, np.ndarray]:
    """(row, col) of the upper triangle of a d x d matrix, column by column."""
    cols = np.repeat(np.arange(d), np.arange(1, d + 1))
    rows = np.concatenate([np.arange(c + 1) for c in range(d)]) if d else np.zeros(0, int)
    return rows, cols


@functools.lru_cache(maxsize=128)
def svec_pattern(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, col, weight) of the scaled svec of a d x d symmetric matrix, the order of a PSD
    cone's rows in the conic form: the upper triangle column by column, off-diagonal entries
    stored times sqrt 2 (``weight`` = 1/sqrt 2 takes them back to the matrix).  Cached and
    read-only."""
    rows, cols = _triangle(d)
    weight = np.where(rows == cols, 1.0, 1.0 / _SQRT2)
    for a in (rows, cols, weight):
        a.setflags(write=False)
    return rows, cols, weight


def _tri_index(r: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Position of (r, c), r <= c, in the column-by-column upper triangle."""
    return c * (c + 1) // 2 + r


def _scalar_map(term: Term) -> np.ndarray:
    """For each entry of vec(op(V)) (column-major), the index of the scalar of V."""
    v = term.variable
    ir, ic = term.inner_shape
    a, b = np.meshgrid(np.arange(ir), np.arange(ic), indexing="ij")
    a, b = a.ravel(order="F"), b.ravel(order="F")  # position a + b*ir of op(V)
    if v.symmetric:
        return _tri_index(np.minimum(a, b), np.maximum(a, b))
    if term.transpose:  # op(V)[a, b] = V[b, a]
        return b + a * v.shape[0]
    return a + b * v.shape[0]


#: Below this many entries, a term's coefficient matrix is formed densely with NumPy: the
#: robust rotor LMI has thousands of small terms, for which building SciPy sparse matrices
#: took longer than the products themselves.
DENSE_TERM_ENTRIES = 1 << 18


def _term_coefficients(term: Term):
    """d vec(term) / d scalars(V): dense array or sparse matrix, shape (r*c, V.size).

    Dense when both factors are given or the result is small (:data:`DENSE_TERM_ENTRIES`).
    """
    ir, ic = term.inner_shape
    r = ir if term.left is None else term.left.shape[0]
    c = ic if term.right is None else term.right.shape[1]
    Pi = sp.csr_matrix(
        (np.ones(ir * ic), (np.arange(ir * ic), _scalar_map(term))), shape=(ir * ic, term.variable.size)
    )
    if (term.left is not None and term.right is not None) or r * c * term.variable.size <= DENSE_TERM_ENTRIES:
        left = np.eye(ir) if term.left is None else term.left
        right = np.eye(ic) if term.right is None else term.right
        K = np.kron(right.T, left) * term.scale  # d vec(term) / d vec(op(V))
        return np.asarray((Pi.T @ K.T).T)
    left = sp.identity(ir, format="csr") if term.left is None else sp.csr_matrix(term.left)
    right_t = sp.identity(ic, format="csr") if term.right is None else sp.csr_matrix(term.right.T)
    return (sp.kron(right_t, left, format="csr") * term.scale) @ Pi


@functools.lru_cache(maxsize=256)
def _selection(r: int, c: int, diagonal: bool, sqrt2: bool):
    """Rows of vec(E) (r x c, column-major) combined into the stored entries of a block.

    Returns (S, a, b): S maps vec(E) to the stored entries, which are the entries (a, b)
    of the block -- all of them for an off-diagonal block (weight sqrt2 when ``sqrt2``),
    the upper triangle of the symmetric part for a diagonal one.
    """
    if not diagonal:
        a, b = np.meshgrid(np.arange(r), np.arange(c), indexing="ij")
        a, b = a.ravel(order="F"), b.ravel(order="F")
        w = _SQRT2 if sqrt2 else 1.0
        S = sp.identity(r * c, format="csr") * w
        return S, a, b
    a, b = _triangle(r)
    w = np.where(a == b, 1.0, _SQRT2 if sqrt2 else 1.0)
    rows = np.concatenate([np.arange(a.size)] * 2)
    cols = np.concatenate([a + b * r, b + a * r])
    S = sp.csr_matrix((np.concatenate([w, w]) / 2.0, (rows, cols)), shape=(a.size, r * r))
    return S, a, b


@dataclass(frozen=True)
class ConicForm:
    r"""An SDP as Clarabel data: :math:`\min q^Tx` s.t. :math:`Ax + s = b`, :math:`s\in\mathcal K`.

    Attributes
    ----------
    q, A, b : ndarray, csc_matrix, ndarray
    cones : tuple of (kind, dim)
        ``("nonneg", d)`` or ``("psd", n)`` in row order.
    offsets : dict
        Variable -> first index of its scalars in x.
    lmi_rows : tuple of (first row, size, is_psd)
        Where each LMI of ``sdp.lmis`` sits in the rows of A.
    objective_constant : float
        Added to :math:`q^Tx` to give the SDP objective.
    assembly_time_s : float
    """

    sdp: SDP
    q: np.ndarray
    A: sp.csc_matrix
    b: np.ndarray
    cones: tuple[tuple[str, int], ...]
    offsets: dict
    lmi_rows: tuple[tuple[int, int, bool], ...]
    objective_constant: float
    assembly_time_s: float

    def clarabel_cones(self) -> list:
        make = {"nonneg": clarabel.NonnegativeConeT, "psd": clarabel.PSDTriangleConeT}
        return [make[kind](dim) for kind, dim in self.cones]

    def unpack(self, x: np.ndarray) -> dict[Variable, np.ndarray]:
        """Variable values from a solution vector x."""
        out = {}
        for v, off in self.offsets.items():
            s = x[off : off + v.size]
            if v.symmetric:
                n = v.shape[0]
                M = np.zeros((n, n))
                r, c = _triangle(n)
                M[r, c] = s
                M[c, r] = s
            else:
                M = s.reshape(v.shape, order="F")
            out[v] = M
        return out

    def lmi_duals(self, z: np.ndarray) -> list[np.ndarray]:
        """The dual matrix of each LMI from Clarabel's z (scaled svec -> symmetric)."""
        out = []
        for first, d, is_psd in self.lmi_rows:
            if not is_psd:
                out.append(z[first : first + 1].reshape(1, 1).copy())
                continue
            r, c, w = svec_pattern(d)
            s = z[first : first + r.size] * w
            M = np.zeros((d, d))
            M[r, c] = s
            M[c, r] = s
            out.append(M)
        return out


class _Rows:
    """COO accumulator for A (stored as -coefficients) and b."""

    def __init__(self, offsets: dict):
        self.offsets = offsets
        self.rows: list[np.ndarray] = []
        self.cols: list[np.ndarray] = []
        self.vals: list[np.ndarray] = []
        self.b: list[np.ndarray] = []
        self.count = 0

    def add_entries(self, expr: Affine, global_rows: np.ndarray, S) -> None:
        """The stored entries of ``expr`` (S applied to vec(expr)) go to ``global_rows``."""
        for term in expr.terms:
            K = S @ _term_coefficients(term)
            if sp.issparse(K):
                K = K.tocoo()
                r, c, v = K.row, K.col, K.data
            else:
                r, c = np.nonzero(K)
                v = K[r, c]
            self.rows.append(global_rows[r].astype(np.int64))
            self.cols.append((c + self.offsets[term.variable]).astype(np.int64))
            self.vals.append(-v)
        const = S @ expr.constant.ravel(order="F")
        self.b.append((global_rows, np.asarray(const).ravel()))

    def reserve(self, k: int) -> int:
        first = self.count
        self.count += k
        return first


def _lmi_rows(lmi: LMI, acc: _Rows, psd: bool) -> None:
    first = acc.reserve(lmi.size * (lmi.size + 1) // 2 if psd else 1)
    off = lmi.offsets
    for i, row in enumerate(lmi.blocks):
        for j_rel, expr in enumerate(row):
            j = i + j_rel
            r, c = lmi.sizes[i], lmi.sizes[j]
            S, a, b = _selection(r, c, diagonal=(i == j), sqrt2=psd)
            global_rows = first + _tri_index(off[i] + a, off[j] + b)
            acc.add_entries(expr, global_rows, S)


def compile_sdp(sdp: SDP) -> ConicForm:
    """Assemble ``sdp`` into a :class:`ConicForm` (see the module docstring)."""
    t0 = time.perf_counter()
    offsets: dict[Variable, int] = {}
    n = 0
    for v in sdp.variables:
        offsets[v] = n
        n += v.size
    q = np.zeros(n)
    for v, G in sdp.objective.coefficients:
        G = np.asarray(G, dtype=float)
        if v.symmetric:
            r, c = _triangle(v.shape[0])
            q[offsets[v] : offsets[v] + v.size] += np.where(r == c, G[r, c], G[r, c] + G[c, r])
        else:
            q[offsets[v] : offsets[v] + v.size] += G.ravel(order="F")
    acc = _Rows(offsets)
    cones: list[tuple[str, int]] = []
    for ineq in sdp.inequalities:
        first = acc.reserve(1)
        for v, G in ineq.coefficients:
            coef = np.asarray(G, dtype=float)
            if v.symmetric:
                rr, cc = _triangle(v.shape[0])
                coef = np.where(rr == cc, coef[rr, cc], coef[rr, cc] + coef[cc, rr])
            else:
                coef = coef.ravel(order="F")
            nz = np.nonzero(coef)[0]
            acc.rows.append(np.full(nz.size, first, dtype=np.int64))
            acc.cols.append((nz + offsets[v]).astype(np.int64))
            acc.vals.append(-coef[nz])
        acc.b.append((np.array([first]), np.array([ineq.constant])))
        cones.append(("nonneg", 1))
    lmi_rows = []
    for lmi in sdp.lmis:
        psd = lmi.size > 1
        lmi_rows.append((acc.count, lmi.size, psd))
        _lmi_rows(lmi, acc, psd)
        cones.append(("psd", lmi.size) if psd else ("nonneg", 1))
    m = acc.count
    rows = np.concatenate(acc.rows) if acc.rows else np.zeros(0, np.int64)
    cols = np.concatenate(acc.cols) if acc.cols else np.zeros(0, np.int64)
    vals = np.concatenate(acc.vals) if acc.vals else np.zeros(0)
    A = sp.csc_matrix((vals, (rows, cols)), shape=(m, n))
    A.sum_duplicates()
    A.eliminate_zeros()
    bvec = np.zeros(m)
    for idx, val in acc.b:
        np.add.at(bvec, idx, val)
    return ConicForm(
        sdp, q, A, bvec, tuple(cones), offsets, tuple(lmi_rows), float(sdp.objective.constant), time.perf_counter() - t0
    )


@dataclass(frozen=True)
class ConicRun:
    """Raw outcome of one interior-point solve of a :class:`ConicForm` (Clarabel here, or the
    structured path of :mod:`lmi.backends.structured`); ``z`` is in the form's row layout
    (scaled svec), so :meth:`ConicForm.lmi_duals` reads it."""

    status: str
    x: np.ndarray
    z: np.ndarray
    objective: float
    dual_objective: float
    iterations: int
    solve_time_s: float
    info: dict


def solve_conic(form: ConicForm, settings: dict | None = None) -> ConicRun:
    """Solve ``form`` with ``clarabel.DefaultSolver``; ``settings`` are Clarabel settings.

    Raises ``ValueError`` naming an unknown setting.
    """
    s = clarabel.DefaultSettings()
    s.verbose = False
    for key, value in (settings or {}).items():
        if not hasattr(s, key):
            raise ValueError(f"unknown Clarabel setting {key!r}")
        setattr(s, key, value)
    n = form.q.size
    P = sp.csc_matrix((n, n))
    solver = clarabel.DefaultSolver(P, form.q, form.A, form.b, form.clarabel_cones(), s)
    sol = solver.solve()
    # Residual diagnostics (Clarabel >= 0.11 has get_info; older versions report NaN here).
    info = solver.get_info() if hasattr(solver, "get_info") else None
    return ConicRun(
        status=str(sol.status),
        x=np.asarray(sol.x),
        z=np.asarray(sol.z),
        objective=float(sol.obj_val) + form.objective_constant,
        dual_objective=float(sol.obj_val_dual) + form.objective_constant,
        iterations=int(sol.iterations),
        solve_time_s=float(sol.solve_time),
        info={
            "gap_rel": float(getattr(info, "gap_rel", math.nan)),
            "res_primal": float(getattr(info, "res_primal", math.nan)),
            "res_dual": float(getattr(info, "res_dual", math.nan)),
        },
    )
