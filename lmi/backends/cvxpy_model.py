"""Translation of an :class:`~lmi.problem.SDP` into a cvxpy problem.

Each :class:`~lmi.problem.Term` becomes ``scale * L @ op(V) @ R`` on a cvxpy variable
(``symmetric=True`` for symmetric unknowns), each LMI a ``cp.bmat`` whose lower blocks
are the transposes of the upper ones (cvxpy's ``>>`` constrains the symmetric part,
which symmetrizes the diagonal blocks), each scalar inequality ``expr >= 0``.  This is the
modelling-layer path of DESIGN.md ("cvxpy is the modelling layer"): it serves the
SCS and CVXOPT cross-checks, and with Clarabel it measures the cost of cvxpy's
canonicalization against the direct assembly (``benchmarks/lmi.py``).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from lmi.problem import SDP, Affine, Term, Variable

__all__ = ["to_cvxpy"]


def _term(t: Term, var: cp.Variable) -> cp.Expression:
    e = var.T if t.transpose else var
    if t.left is not None:
        e = t.left @ e
    if t.right is not None:
        e = e @ t.right
    return t.scale * e if t.scale != 1.0 else e


def _expr(a: Affine, vars_: dict[Variable, cp.Variable]) -> cp.Expression:
    out = cp.Constant(a.constant)
    for t in a.terms:
        out = out + _term(t, vars_[t.variable])
    return out


def to_cvxpy(sdp: SDP) -> tuple[cp.Problem, dict[Variable, cp.Variable], list[cp.Constraint]]:
    """The cvxpy problem of ``sdp``, its variables, and the LMI constraints in order."""
    vars_ = {v: cp.Variable(v.shape, symmetric=v.symmetric, name=v.name) for v in sdp.variables}
    constraints: list[cp.Constraint] = []
    lmi_constraints = []
    for lmi in sdp.lmis:
        k = len(lmi.sizes)
        grid: list[list[cp.Expression | None]] = [[None] * k for _ in range(k)]
        for i, row in enumerate(lmi.blocks):
            for j_rel, e in enumerate(row):
                j = i + j_rel
                x = _expr(e, vars_)
                grid[i][j] = x
                if i != j:
                    grid[j][i] = x.T
        M = grid[0][0] if k == 1 else cp.bmat(grid)
        con = (M >= 0) if lmi.size == 1 else (M >> 0)
        lmi_constraints.append(con)
    constraints += [_linear(q, vars_) >= 0 for q in sdp.inequalities]
    constraints += lmi_constraints
    problem = cp.Problem(cp.Minimize(_linear(sdp.objective, vars_)), constraints)
    return problem, vars_, lmi_constraints


def _linear(lin, vars_: dict[Variable, cp.Variable]) -> cp.Expression:
    """A :class:`~lmi.problem.Linear` as a cvxpy scalar expression."""
    out = cp.Constant(float(lin.constant))
    for v, G in lin.coefficients:
        out = out + cp.sum(cp.multiply(np.asarray(G, dtype=float), vars_[v]))
    return out
