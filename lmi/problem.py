r"""LMI problems as data: matrix variables, affine matrix expressions, LMIs and SDPs.

A formulation (:mod:`lmi.formulations.state_feedback`, :mod:`lmi.formulations.robust`,
:mod:`lmi.formulations.output_feedback`, ...) returns an :class:`SDP` built from these
objects; nothing here knows about a solver.  The
same :class:`SDP` is compiled either directly into Clarabel's sparse conic form
(:mod:`lmi.backends.sparse_clarabel`) or into a cvxpy problem (:mod:`lmi.backends.cvxpy_model`), and it can
be evaluated at any point with NumPy (:meth:`LMI.matrix`, :meth:`SDP.violations`), which
is how the tests check a formulation against an independent solution (e.g. the periodic
Riccati solution) without a solver.

The objects:

* :class:`Variable` -- a symmetric or a full real matrix unknown.
* :class:`Affine` -- a matrix-valued affine expression
  :math:`F_0 + \sum_t s_t\,L_t\,\mathrm{op}_t(V_t)\,R_t` with constant matrices
  :math:`L_t, R_t` (``None`` = identity, kept symbolic so that the compiled constraint
  matrix stays sparse) and :math:`\mathrm{op}` the identity or the transpose.  NumPy
  arrays combine with it through ``@``, ``+``, ``-`` and scalars through ``*``.
* :class:`Linear` -- a scalar linear functional :math:`c_0 + \sum_V \langle G_V, V\rangle`
  (Frobenius inner product), e.g. :func:`trace` of an :class:`Affine`.
* :class:`LMI` -- a symmetric block matrix :math:`\mathcal F(x) \succeq 0` given by its
  upper block triangle (the lower one is the transpose).  Strict LMIs of the papers are
  posed non-strictly: the H2 optima are infima on the boundary, and every design is
  certified afterwards (closed-loop multipliers, periodic Lyapunov H2).
* :class:`SDP` -- minimize a :class:`Linear` over LMIs and scalar inequalities
  :math:`\ell(x) \ge 0`.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

__all__ = [
    "Variable",
    "Term",
    "Affine",
    "Linear",
    "LMI",
    "SDP",
    "trace",
    "as_affine",
    "scalar_identity",
]

Values = Mapping["Variable", np.ndarray]


@dataclass(frozen=True, eq=False)
class Variable:
    """A matrix unknown of shape ``shape``; symmetric ones hold ``n(n+1)/2`` scalars.

    Compared and hashed by identity: two variables with the same name are different
    unknowns (names are for printing and for reading solutions).
    """

    name: str
    shape: tuple[int, int]
    symmetric: bool = False

    def __post_init__(self) -> None:
        r, c = self.shape
        if r < 1 or c < 1:
            raise ValueError(f"variable {self.name}: shape must be positive, got {self.shape}")
        if self.symmetric and r != c:
            raise ValueError(f"variable {self.name}: a symmetric variable must be square, got {self.shape}")

    @classmethod
    def sym(cls, name: str, n: int) -> "Variable":
        """A symmetric n x n unknown."""
        return cls(name, (int(n), int(n)), True)

    @classmethod
    def full(cls, name: str, rows: int, cols: int) -> "Variable":
        """A full rows x cols unknown."""
        return cls(name, (int(rows), int(cols)), False)

    @property
    def size(self) -> int:
        """Number of scalar unknowns."""
        r, c = self.shape
        return r * (r + 1) // 2 if self.symmetric else r * c

    @property
    def T(self) -> "Affine":
        return as_affine(self).T

    def __repr__(self) -> str:
        kind = "sym" if self.symmetric else "full"
        return f"Variable({self.name!r}, {self.shape[0]}x{self.shape[1]} {kind})"

    # Arithmetic goes through Affine.
    __array_ufunc__ = None

    def __matmul__(self, other):
        return as_affine(self) @ other

    def __rmatmul__(self, other):
        return other @ as_affine(self)

    def __add__(self, other):
        return as_affine(self) + other

    __radd__ = __add__

    def __sub__(self, other):
        return as_affine(self) - other

    def __rsub__(self, other):
        return other - as_affine(self)

    def __neg__(self):
        return -as_affine(self)

    def __mul__(self, scalar):
        return as_affine(self) * scalar

    __rmul__ = __mul__


@dataclass(frozen=True)
class Term:
    """``scale * left @ op(variable) @ right`` with ``op`` = transpose when ``transpose``.

    ``left`` / ``right`` ``None`` mean the identity (kept symbolic for sparsity).
    """

    variable: Variable
    left: np.ndarray | None = None
    right: np.ndarray | None = None
    transpose: bool = False
    scale: float = 1.0

    @property
    def inner_shape(self) -> tuple[int, int]:
        r, c = self.variable.shape
        return (c, r) if self.transpose else (r, c)

    @property
    def shape(self) -> tuple[int, int]:
        r, c = self.inner_shape
        return (self.left.shape[0] if self.left is not None else r, self.right.shape[1] if self.right is not None else c)

    def value(self, values: Values) -> np.ndarray:
        V = np.asarray(values[self.variable], dtype=float)
        M = V.T if self.transpose else V
        if self.left is not None:
            M = self.left @ M
        if self.right is not None:
            M = M @ self.right
        return self.scale * M

    def transposed(self) -> "Term":
        left = None if self.right is None else self.right.T
        right = None if self.left is None else self.left.T
        flip = False if self.variable.symmetric else not self.transpose
        return Term(self.variable, left, right, flip, self.scale)


def _matrix(value, name: str = "constant") -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1)
    if arr.ndim != 2:
        raise ValueError(f"{name}: expected a matrix, got shape {arr.shape}")
    return arr


@dataclass(frozen=True)
class Affine:
    r"""Matrix affine expression :math:`F_0 + \sum_t s_tL_t\,\mathrm{op}(V_t)\,R_t`."""

    constant: np.ndarray
    terms: tuple[Term, ...] = ()

    __array_ufunc__ = None

    def __post_init__(self) -> None:
        for t in self.terms:
            if t.shape != self.constant.shape:
                raise ValueError(f"term of shape {t.shape} in an expression of shape {self.constant.shape}")

    @property
    def shape(self) -> tuple[int, int]:
        return self.constant.shape

    @property
    def T(self) -> "Affine":
        return Affine(self.constant.T, tuple(t.transposed() for t in self.terms))

    @property
    def variables(self) -> list[Variable]:
        return list(dict.fromkeys(t.variable for t in self.terms))

    def value(self, values: Values) -> np.ndarray:
        """The numeric value at ``values`` (a mapping Variable -> array)."""
        out = np.array(self.constant, dtype=float, copy=True)
        for t in self.terms:
            out += t.value(values)
        return out

    def __add__(self, other) -> "Affine":
        if isinstance(other, (int, float)) and other == 0:
            return self
        o = as_affine(other)
        if o.shape != self.shape:
            raise ValueError(f"cannot add shapes {self.shape} and {o.shape}")
        return Affine(self.constant + o.constant, self.terms + o.terms)

    __radd__ = __add__

    def __neg__(self) -> "Affine":
        return self * -1.0

    def __sub__(self, other) -> "Affine":
        return self + (-as_affine(other))

    def __rsub__(self, other) -> "Affine":
        return as_affine(other) - self

    def __mul__(self, scalar) -> "Affine":
        s = float(scalar)
        return Affine(s * self.constant, tuple(Term(t.variable, t.left, t.right, t.transpose, s * t.scale) for t in self.terms))

    __rmul__ = __mul__

    def __matmul__(self, other) -> "Affine":
        M = _matrix(other)
        if M.shape[0] != self.shape[1]:
            raise ValueError(f"cannot multiply {self.shape} by {M.shape}")
        terms = tuple(
            Term(t.variable, t.left, M if t.right is None else t.right @ M, t.transpose, t.scale) for t in self.terms
        )
        return Affine(self.constant @ M, terms)

    def __rmatmul__(self, other) -> "Affine":
        M = _matrix(other)
        if M.shape[1] != self.shape[0]:
            raise ValueError(f"cannot multiply {M.shape} by {self.shape}")
        terms = tuple(
            Term(t.variable, M if t.left is None else M @ t.left, t.right, t.transpose, t.scale) for t in self.terms
        )
        return Affine(M @ self.constant, terms)


def as_affine(value) -> Affine:
    """An :class:`Affine` from a Variable, an Affine or a constant array."""
    if isinstance(value, Affine):
        return value
    if isinstance(value, Variable):
        return Affine(np.zeros(value.shape), (Term(value),))
    return Affine(_matrix(value))


def scalar_identity(t: Variable, n: int) -> Affine:
    """:math:`t I_n` for a 1 x 1 variable t (n rank-one terms, kept sparse)."""
    if t.shape != (1, 1):
        raise ValueError(f"scalar_identity needs a 1 x 1 variable, got {t.name} of shape {t.shape}")
    terms = []
    for i in range(n):
        e = np.zeros((n, 1))
        e[i, 0] = 1.0
        terms.append(Term(t, e, e.T))
    return Affine(np.zeros((n, n)), tuple(terms))


@dataclass(frozen=True)
class Linear:
    r"""Scalar linear functional :math:`c_0 + \sum_V \langle G_V, V\rangle_F`."""

    constant: float = 0.0
    coefficients: tuple[tuple[Variable, np.ndarray], ...] = ()

    def value(self, values: Values) -> float:
        return float(self.constant + sum(np.sum(G * np.asarray(values[v])) for v, G in self.coefficients))

    @property
    def variables(self) -> list[Variable]:
        return list(dict.fromkeys(v for v, _ in self.coefficients))

    def __add__(self, other) -> "Linear":
        if isinstance(other, (int, float)):
            return Linear(self.constant + float(other), self.coefficients)
        return Linear(self.constant + other.constant, self.coefficients + other.coefficients)

    __radd__ = __add__

    def __mul__(self, scalar) -> "Linear":
        s = float(scalar)
        return Linear(s * self.constant, tuple((v, s * G) for v, G in self.coefficients))

    __rmul__ = __mul__

    def __neg__(self) -> "Linear":
        return self * -1.0

    def __sub__(self, other) -> "Linear":
        return self + (-other if isinstance(other, Linear) else -float(other))

    def __rsub__(self, other) -> "Linear":
        return (-self) + other


def trace(expr) -> Linear:
    r""":math:`\operatorname{tr}` of a square :class:`Affine` as a :class:`Linear`.

    :math:`\operatorname{tr}(sL V R) = \langle sL^TR^T, V\rangle` and
    :math:`\operatorname{tr}(sLV^TR) = \langle sRL, V\rangle`.
    """
    e = as_affine(expr)
    if e.shape[0] != e.shape[1]:
        raise ValueError(f"trace of a non-square expression {e.shape}")
    coefs = []
    for t in e.terms:
        r, c = t.inner_shape
        L = t.left if t.left is not None else np.eye(r)
        R = t.right if t.right is not None else np.eye(c)
        G = R @ L if t.transpose else L.T @ R.T
        coefs.append((t.variable, t.scale * G))
    return Linear(float(np.trace(e.constant)), tuple(coefs))


def _block_shapes(rows: Sequence[Sequence]) -> list[int]:
    sizes = []
    for i, row in enumerate(rows):
        d = row[i]
        if isinstance(d, (int, float)) or d is None:
            raise ValueError(f"diagonal block {i} must be a matrix expression, not {d!r}")
        shape = as_affine(d).shape
        if shape[0] != shape[1]:
            raise ValueError(f"diagonal block {i} must be square, got {shape}")
        sizes.append(shape[0])
    return sizes


@dataclass(frozen=True)
class LMI:
    r"""The linear matrix inequality :math:`\mathcal F(x) \succeq 0`.

    Attributes
    ----------
    name : str
    blocks : tuple of tuple of Affine
        ``blocks[i][j - i]`` is block (i, j), j >= i; diagonal blocks must be symmetric
        expressions (they are symmetrized on compilation).
    sizes : tuple of int
        Block sizes.
    """

    name: str
    blocks: tuple[tuple[Affine, ...], ...]
    sizes: tuple[int, ...]

    @classmethod
    def from_blocks(cls, name: str, rows: Sequence[Sequence]) -> "LMI":
        """Build from a square list of block rows; entries below the diagonal are ignored.

        Entries may be Affine, Variable, arrays, or ``0`` for a zero block.
        """
        sizes = _block_shapes(rows)
        upper = []
        for i, row in enumerate(rows):
            if len(row) != len(sizes):
                raise ValueError(f"{name}: block row {i} has {len(row)} entries, expected {len(sizes)}")
            out = []
            for j in range(i, len(sizes)):
                e = row[j]
                if isinstance(e, (int, float)) and e == 0:
                    e = np.zeros((sizes[i], sizes[j]))
                a = as_affine(e)
                if a.shape != (sizes[i], sizes[j]):
                    raise ValueError(f"{name}: block ({i}, {j}) has shape {a.shape}, expected {(sizes[i], sizes[j])}")
                out.append(a)
            upper.append(tuple(out))
        return cls(name, tuple(upper), tuple(sizes))

    @property
    def size(self) -> int:
        return int(sum(self.sizes))

    @property
    def offsets(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.sizes)]).astype(int)

    @property
    def variables(self) -> list[Variable]:
        return list(dict.fromkeys(v for row in self.blocks for e in row for v in e.variables))

    def matrix(self, values: Values) -> np.ndarray:
        """The symmetric matrix :math:`\\mathcal F` at ``values``."""
        off = self.offsets
        F = np.zeros((self.size, self.size))
        for i, row in enumerate(self.blocks):
            for j_rel, e in enumerate(row):
                j = i + j_rel
                v = e.value(values)
                if i == j:
                    v = 0.5 * (v + v.T)
                F[off[i] : off[i + 1], off[j] : off[j + 1]] = v
                F[off[j] : off[j + 1], off[i] : off[i + 1]] = v.T
        return F

    def min_eigenvalue(self, values: Values) -> float:
        return float(np.linalg.eigvalsh(self.matrix(values))[0])


@dataclass(frozen=True)
class SDP:
    r"""minimize ``objective`` subject to ``lmis`` (⪰ 0) and ``inequalities`` (≥ 0).

    Attributes
    ----------
    name : str
        What the problem is.
    objective : Linear
        Minimized.
    lmis : tuple of LMI
    inequalities : tuple of Linear
        Each constrained to be nonnegative.
    reference : str
        The paper / equation the formulation follows.
    """

    name: str
    objective: Linear
    lmis: tuple[LMI, ...]
    inequalities: tuple[Linear, ...] = ()
    reference: str = ""
    variables: tuple[Variable, ...] = field(init=False)

    def __post_init__(self) -> None:
        seen: dict[Variable, None] = {}
        for item in (
            self.objective.variables,
            *(l.variables for l in self.lmis),
            *(q.variables for q in self.inequalities),
        ):
            for v in item:
                seen.setdefault(v)
        object.__setattr__(self, "variables", tuple(seen))

    @property
    def n_scalars(self) -> int:
        """Number of scalar unknowns."""
        return int(sum(v.size for v in self.variables))

    def summary(self) -> dict:
        """Sizes: scalar unknowns, PSD block sizes (size -> count), svec rows."""
        return {
            "name": self.name,
            "scalar_variables": self.n_scalars,
            "psd_blocks": dict(sorted(Counter(l.size for l in self.lmis).items())),
            "psd_rows": int(sum(l.size * (l.size + 1) // 2 for l in self.lmis)),
            "inequalities": len(self.inequalities),
        }

    def violations(self, values: Values) -> dict:
        """Largest violation of each constraint family at ``values`` (0 when feasible).

        ``lmi``: max over LMIs of ``-lambda_min``; ``inequality``: max of ``-value``.
        """
        lmi = max((-l.min_eigenvalue(values) for l in self.lmis), default=-math.inf)
        ineq = max((-q.value(values) for q in self.inequalities), default=-math.inf)
        return {"lmi": max(lmi, 0.0), "inequality": max(ineq, 0.0)}

