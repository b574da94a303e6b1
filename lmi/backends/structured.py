r"""A structure-exploiting interior-point path: CVXOPT's ``conelp`` with a block normal-equation KKT solver.

The SDP is the conic form assembled by :func:`lmi.backends.sparse_clarabel.compile_sdp`,
:math:`\min c^Tx` s.t. :math:`Gx + s = h`, :math:`s \in \mathcal K` (nonnegative orthant ×
PSD cones), handed to CVXOPT's primal-dual path-following driver ``conelp``
(Vandenberghe 2010, "The CVXOPT linear and quadratic cone program solvers") with a user
``kktsolver`` (its documentation, "Exploiting Structure").  Each iteration needs the
solution of

.. math::

    \begin{bmatrix} 0 & G^T \\ G & -W^TW \end{bmatrix}
    \begin{bmatrix} u_x \\ u_z \end{bmatrix} = \begin{bmatrix} b_x \\ b_z \end{bmatrix},

which is solved through the normal equations
:math:`H u_x = b_x + G^T(W^TW)^{-1}b_z`, :math:`W u_z = W^{-T}(Gu_x - b_z)` with

.. math::

    H = \sum_{\text{rows } r\ \text{of the orthant}} \frac{g_rg_r^T}{d_r^2}
      + \sum_{\text{PSD cones } c} \big[\operatorname{tr}(F_{c,i}S_cF_{c,j}S_c)\big]_{ij},
    \qquad S_c = (r_cr_c^T)^{-1},

(:math:`W_c(X) = r_c^TXr_c` is CVXOPT's Nesterov-Todd scaling of cone c, :math:`F_{c,i}`
the coefficient of the i-th scalar unknown in LMI c).  Four structures are used:

* **Blocks from the terms.**  An LMI is a sum of terms
  :math:`s\,L\,\mathrm{op}(V)\,R` placed in block (i, j) of the matrix (plus the
  transpose).  For two terms :math:`X_1 = L_1M_1R_1`, :math:`X_2 = L_2M_2R_2` of the same
  cone,

  .. math::

      \operatorname{tr}(X_1SX_2S) = \operatorname{vec}(M_1)^T\big((R_1SL_2)\otimes(R_2SL_1)^T\big)
      \operatorname{vec}(M_2^T),\qquad
      \operatorname{tr}(X_1SX_2^TS) = \operatorname{vec}(M_1)^T\big((R_1SR_2^T)\otimes(L_2^TSL_1)^T\big)
      \operatorname{vec}(M_2),

  so the block :math:`H_{V_1V_2}` costs the size of the block, not :math:`t^2` per
  column (t = d(d+1)/2 of a cone of size d), as the generic per-column product would.
* **A sparse block graph.**  :math:`H_{UV} \neq 0` only for variables U, V in a common
  cone; the block graph of a periodic LMI is a ring of steps with step-local variables
  hanging off it, and :class:`lmi.backends.block_cholesky.BlockCholesky` factors it on a
  least-cost elimination order (step-local variables first, then the ring).
* **Cone-local slacks in closed form.**  A cost LMI :math:`[W, B; B^T, N] \succeq 0` whose
  slack W occurs in no other cone (e.g. the H2 cost slacks :math:`W^{(i)}_k` of the robust
  LMI, 18 x 18 on the rotor blade) is formed with W eliminated: the Schur complement of
  its block is the same cone without W, with the off-diagonal block B + KN and a
  block-diagonal scaling (:mod:`lmi.backends.slack_elimination`), and W is recovered after
  the reduced solve.  On the robust rotor LMI this removes more than half of the unknowns
  from the factor and a quarter of its flops.
* **Dense rows as a border.**  Orthant rows that touch more than two variables (e.g.
  :math:`\gamma \ge \sum_k\operatorname{tr}W_k`, which couples a whole period) would
  fill the factor; they enter as a low-rank term :math:`UDU^T`, and the variables that
  occur only there (:math:`\gamma`) as a border, both through a small dense system
  (with :math:`w = DU^Tu_x`):

  .. math::

      \begin{bmatrix} -(D^{-1} + U_y^TH_0^{-1}U_y) & U_z^T \\ U_z & 0\end{bmatrix}
      \begin{bmatrix} w \\ u_z\end{bmatrix} =
      \begin{bmatrix} -U_y^TH_0^{-1}r_y \\ r_z\end{bmatrix},\qquad
      u_y = H_0^{-1}(r_y - U_yw).

The normal equations square the condition number and lose the dual residual on the
degenerate periodic LMIs (measured: on a 2-vertex robust LMI the dual residual stalls at
2e-6 and ``conelp`` ends "unknown" after 42 iterations, also with its own ``refinement``
option, where a dense LDL of the full KKT converges in 14).  Each solve is therefore
refined on the full KKT system -- the residual evaluated with G and W themselves, the
structured solve as the preconditioner, up to :data:`REFINEMENT_STEPS` steps -- which
restores the 14 iterations and the optimum to 3e-10 of Clarabel's.  Per PSD cone the
cheaper of the term method above and the dense one (:math:`H_c = B_c^TB_c` from the
cone's rows of the constraint matrix, for small cones on large variables, e.g. the noise
blocks of a lifted Riccati LMI) is used, by the modelled costs of :func:`plan_sdp`; and
per term pair of the term method, the cheaper of two evaluations of the same entries:
gathered cone by cone in the variables' own coordinates, in cache-sized slabs of rows; or,
where several cones add to one block (the gain variables :math:`G_k, L_k` that all vertices
of a robust LMI share), one batched product that sums those cones before the entries are
taken (:func:`_outer_form`).  The formation is split over the idle cores by threads (NumPy
releases the interpreter lock), the block factor uses them through BLAS; on a loaded
machine both stay on one core (:func:`idle_cores`).
CVXOPT is a dependency of the studio; :func:`available` says whether it imports here (a
platform without its wheels falls back to Clarabel in the automatic choice).
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os
import time
import weakref
from concurrent.futures import ThreadPoolExecutor
import dataclasses
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from lmi.backends.block_cholesky import BlockCholesky, BlockOrdering, block_ordering, elimination_cost
from lmi.backends import slack_elimination
from lmi.backends.sparse_clarabel import ConicForm, ConicRun, _scalar_map, svec_pattern
from lmi.problem import SDP, Variable

__all__ = ["available", "StructuredPlan", "plan_sdp", "solve_structured", "DEFAULT_OPTIONS"]

#: Flop-equivalents per gathered entry of the term method (elementwise NumPy work against
#: BLAS-3 flops; calibrated on the robust rotor LMI).
GATHER_COST = 120.0

#: Flop-equivalents per entry of the outer-product form of a term pair (one batched product
#: summing the cones that share the block, one transposing copy, row and column takes), over
#: the full (unsymmetrized) entries of each block: 1.3x the time per entry of the gathered
#: form (measured on the robust rotor LMI), but on one block per group of sharing cones.
OUTER_COST = 150.0

#: The gathered form of a term with itself evaluates the upper triangle only.
SYMMETRIC_SHARE = 0.6

#: Iterative refinement of each KKT solve on the full system: at most this many steps,
#: stopping once the relative residual is below :data:`REFINEMENT_TOL`.
REFINEMENT_STEPS = 6
REFINEMENT_TOL = 1e-10

#: ``conelp`` options of this path (tighter than CVXOPT's defaults, Clarabel's feasibility
#: and gap tolerances: the periodic H2 optima are compared at 1e-6 relative; ``conelp``'s
#: own refinement is off, the KKT solver refines on the full system itself).
DEFAULT_OPTIONS = {"abstol": 1e-9, "reltol": 1e-8, "feastol": 1e-8, "maxiters": 100, "refinement": 0}


def available() -> bool:
    """True when CVXOPT (the optional dependency of this path) can be imported."""
    return importlib.util.find_spec("cvxopt") is not None


@dataclass(frozen=True)
class _Term:
    r"""A term :math:`c\,L\,\mathrm{op}(V)R` in rows ``rows`` and columns ``cols`` of its LMI
    (plus the transpose); ``pi`` maps vec(op(V)) to the scalars of V (None: identity)."""

    node: int
    start: int  # first scalar of V inside its node
    rows: slice
    cols: slice
    left: np.ndarray
    right: np.ndarray
    coef: float
    pi: sp.csc_matrix | None
    vec_shape: tuple[int, int]

    @property
    def signature(self) -> tuple:
        pi = None
        if self.pi is not None:
            pi = (self.pi.shape, hash((self.pi.indptr.tobytes(), self.pi.indices.tobytes(), self.pi.data.tobytes())))
        return (self.rows.start, self.rows.stop, self.cols.start, self.cols.stop, self.left.shape,
                self.right.shape, self.coef, pi, self.vec_shape)


@dataclass(frozen=True)
class _ConeGroup:
    """PSD cones with the same term layout (e.g. the dynamics LMIs of all steps and vertices),
    processed together: per term position, the stacked data of every cone of the group."""

    cones: np.ndarray  # indices among the PSD cones
    nodes: np.ndarray  # (terms, cones)
    starts: np.ndarray  # (terms, cones)
    lefts: tuple  # per term: (cones, d_i, r)
    rights: tuple  # per term: (cones, c, d_j)
    template: tuple  # the _Term of the first cone, for slices, shapes, coef, pi
    entries: tuple  # per term: the nonzeros of pi, see _pi_entries
    pairs: dict  # (i, j) -> (_SharedBlocks, or None for the gathered form; modelled cost)
    weights: dict  # (i, j) -> per layer pair: 2 c_i c_j outer(w_i, w_j)
    dense: bool  # the dense method is the cheaper one for this layout
    cost: float  # modelled flop-equivalents of one formation of the whole group
    elimination: tuple | None = None  # (slack size p, positions of the K N terms), see _eliminated_terms


@dataclass(frozen=True)
class _SharedBlocks:
    """The cones of a term pair grouped by the normal-matrix block they add to: ``keys[g]`` =
    (node of term i, node of term j, start of i, start of j) of group g, whose ``m`` cones are
    ``perm[g m:(g + 1) m]``."""

    keys: np.ndarray
    perm: np.ndarray
    m: int


def _pi_entries(t: _Term) -> tuple:
    r"""``pi`` column by column as a few layers (w, a, b): scalar s of V enters the term through
    the entries :math:`M[a_\ell[s], b_\ell[s]]` of M = op(V), with weights :math:`w_\ell[s]`
    (zero weight pads a scalar with fewer entries)."""
    r, c = t.vec_shape
    if t.pi is None:
        p = np.arange(r * c)
        return ((np.ones(r * c), p % r, p // r),)
    pi = t.pi
    counts = np.diff(pi.indptr)
    layers = []
    for ell in range(int(counts.max())):
        has = counts > ell
        at = pi.indptr[:-1] + ell
        p = np.where(has, pi.indices[np.minimum(at, pi.indices.size - 1)], 0)
        w = np.where(has, pi.data[np.minimum(at, pi.data.size - 1)], 0.0)
        layers.append((w, p % r, p // r))
    return tuple(layers)


@dataclass(frozen=True)
class StructuredPlan:
    """The symbolic analysis of an SDP for the structured path (done once per problem).

    Attributes
    ----------
    nodes : tuple of tuple of Variable
        Supernodes: variables that occur in exactly the same cones, eliminated together.
    ordering : BlockOrdering
        Elimination order and fill of the block normal matrix.
    border : tuple of Variable
        Variables that occur only in dense orthant rows.
    dense_rows : int
        Orthant rows treated as a low-rank term.
    formation_flops : float
        Modelled flops of forming the block normal matrix once.
    factor_flops : float
        Flops of factoring it once (``ordering.flops``).
    scaling_flops : float
        Modelled flops of the per-iteration cone work (:math:`\\sum_c 10d_c^3`).
    memory_bytes : float
        Estimated peak memory of a solve.
    cone_groups : tuple
        The PSD cones grouped by term layout, with the method chosen for each group.
    local_rows : tuple of int
        Orthant rows (in CVXOPT order) on at most two variables, added to the blocks.
    slacks : dict
        PSD cone index -> its slack variable, eliminated in closed form
        (:mod:`lmi.backends.slack_elimination`; not a node of the factor).
    slack_flops : float
        Flops that eliminating those slacks by block Cholesky steps would add to the factor
        (what a solver without the closed form pays; the automatic choice's model of Clarabel).
    """

    nodes: tuple[tuple[Variable, ...], ...]
    ordering: BlockOrdering
    border: tuple[Variable, ...]
    dense_rows: int
    formation_flops: float
    factor_flops: float
    scaling_flops: float
    memory_bytes: float
    cone_groups: tuple
    local_rows: tuple
    slacks: dict
    slack_flops: float

    @property
    def flops_per_iteration(self) -> float:
        """Formation + factorization + cone work of one interior-point iteration."""
        return self.formation_flops + self.factor_flops + self.scaling_flops

    def to_dict(self) -> dict:
        return {
            "nodes": len(self.nodes),
            "largest_node": max(self.ordering.widths, default=0),
            "border_variables": [v.name for v in self.border],
            "eliminated_slacks": len(self.slacks),
            "slack_flops": self.slack_flops,
            "dense_rows": self.dense_rows,
            "formation_flops": self.formation_flops,
            "factor_flops": self.factor_flops,
            "scaling_flops": self.scaling_flops,
            "memory_bytes": self.memory_bytes,
        }


def _block_terms(expr, rows: slice, cols: slice, diagonal: bool, node_of: dict, start_of: dict) -> list[_Term]:
    """The terms of ``expr`` placed at ``rows`` x ``cols`` of an LMI: on a diagonal block
    (``diagonal``) with half coefficients (the term plus its transpose make the block),
    elsewhere as they are (the transpose goes in the mirrored block)."""
    out = []
    for t in expr.terms:
        r, c = t.inner_shape
        v = t.variable
        L = np.eye(r) if t.left is None else np.asarray(t.left, dtype=float)
        R = np.eye(c) if t.right is None else np.asarray(t.right, dtype=float)
        pi = None
        if v.symmetric and diagonal and L.shape == R.T.shape and np.array_equal(L, R.T):
            # A congruence L V L^T: the (b, a) entry adds the transpose of the (a, b)
            # entry's term, so one entry per scalar, weight 2 off the diagonal.
            a, b, _ = svec_pattern(r)  # the order of a symmetric variable's scalars
            pi = sp.csc_matrix((np.where(a == b, 1.0, 2.0), (a + r * b, np.arange(a.size))), shape=(r * c, v.size))
        elif v.symmetric or t.transpose:
            pi = sp.csc_matrix((np.ones(r * c), (np.arange(r * c), _scalar_map(t))), shape=(r * c, v.size))
        out.append(_Term(node_of[v], start_of[v], rows, cols, L, R, t.scale * (0.5 if diagonal else 1.0), pi, (r, c)))
    return out


def _lmi_terms(lmi, node_of: dict, start_of: dict) -> list[_Term]:
    off = lmi.offsets
    out = []
    for i, row in enumerate(lmi.blocks):
        for j_rel, expr in enumerate(row):
            j = i + j_rel
            out.extend(_block_terms(expr, slice(off[i], off[i + 1]), slice(off[j], off[j + 1]), i == j, node_of, start_of))
    return _merged(out)


def _eliminated_terms(lmi, node_of: dict, start_of: dict) -> tuple[list[_Term], tuple[int, ...]]:
    """Terms of a cone [[W, B], [B^T, N]] whose slack W is eliminated
    (:mod:`lmi.backends.slack_elimination`): those of B and of N, and N's terms once more in
    the off-diagonal block (K N), with the left factors that are premultiplied by K at each
    iteration.  Returns the terms and the positions of the K N terms."""
    off = lmi.offsets
    top, rest = slice(off[0], off[1]), slice(off[1], off[2])
    N = lmi.blocks[1][0]
    base = _merged(_block_terms(lmi.blocks[0][1], top, rest, False, node_of, start_of)
                   + _block_terms(N, rest, rest, True, node_of, start_of))
    # K times the symmetric part (N + N^T)/2, which is what the diagonal block means (it may
    # be written unsymmetrically, e.g. 2 A P for A P + P A^T)
    kn = _merged([
        dataclasses.replace(t, coef=0.5 * t.coef)
        for t in _block_terms(N, top, rest, False, node_of, start_of) + _block_terms(N.T, top, rest, False, node_of, start_of)
    ])
    return base + kn, tuple(range(len(base), len(base) + len(kn)))


def _eliminable(lmi, incidence: dict, c: int) -> Variable | None:
    """The slack W of a PSD cone [[W, B], [B^T, N]] that can be eliminated in closed form:
    a symmetric variable alone in block (1, 1) (identity coefficient) and in no other cone
    or local orthant row (dense rows, e.g. a trace bound, are allowed); else None."""
    if len(lmi.sizes) != 2 or len(lmi.blocks[0][0].terms) != 1:
        return None
    t = lmi.blocks[0][0].terms[0]
    v = t.variable
    if not v.symmetric or t.left is not None or t.right is not None or t.scale != 1.0:
        return None
    if incidence[v] != [("psd", c)] or v in lmi.blocks[0][1].variables or v in lmi.blocks[1][0].variables:
        return None
    return v


def _merged(terms: list[_Term]) -> list[_Term]:
    """Terms of one variable with the same L, R and place (e.g. :math:`G + G^T`) as one term
    whose ``pi`` carries both coefficients: one block product instead of four."""
    out: list[_Term] = []
    for t in terms:
        for k, u in enumerate(out):
            if (u.node, u.start, u.rows, u.cols, u.vec_shape) == (t.node, t.start, t.rows, t.cols, t.vec_shape) \
                    and u.left.shape == t.left.shape and u.right.shape == t.right.shape \
                    and np.array_equal(u.left, t.left) and np.array_equal(u.right, t.right):
                size = u.vec_shape[0] * u.vec_shape[1]
                pu = u.pi if u.pi is not None else sp.identity(size, format="csc")
                pt = t.pi if t.pi is not None else sp.identity(size, format="csc")
                if pu.shape != pt.shape:
                    continue
                merged = sp.csc_matrix(u.coef * pu + t.coef * pt)
                merged.eliminate_zeros()
                merged.sort_indices()
                out[k] = _Term(u.node, u.start, u.rows, u.cols, u.left, u.right, 1.0, merged, u.vec_shape)
                break
        else:
            out.append(t)
    return out


def _pair_plans(nodes: np.ndarray, starts: np.ndarray, entries, shapes, form: str | None = None,
                needed=None) -> tuple[dict, float]:
    """Per term pair (i <= j) of a group: the cheaper of the gathered and the outer-product form
    (:func:`_group_blocks`), and the modelled cost of one formation of the group by terms.
    ``form`` = "gathered" or "outer" imposes one form (where the outer one applies);
    ``needed(i, j)`` false leaves a pair out (it contributes nothing)."""
    cones = nodes.shape[1]
    plans, cost = {}, 0.0
    for i in range(len(entries)):
        for j in range(i, len(entries)):
            if needed is not None and not needed(i, j):
                continue
            gathered = GATHER_COST * cones * sum(w1.size for w1, _, _ in entries[i]) * sum(
                w2.size for w2, _, _ in entries[j]) * (SYMMETRIC_SHARE if i == j else 1.0)
            keys = np.stack([nodes[i], nodes[j], starts[i], starts[j]], axis=1)
            uniq, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
            full = shapes[i][0] * shapes[i][1] * shapes[j][0] * shapes[j][1]
            outer = OUTER_COST * uniq.shape[0] * full
            cheaper = outer < gathered if form is None else form == "outer"
            if counts.min() == counts.max() and cheaper:
                plans[(i, j)] = (_SharedBlocks(uniq, np.argsort(inverse.ravel(), kind="stable"), int(counts[0])), outer)
                cost += outer
            else:
                plans[(i, j)] = (None, gathered)
                cost += gathered
    return plans, cost


def _dense_cost(d: int, v: int) -> float:
    """Modelled flops of the dense method on one cone of size d on v scalars."""
    t = d * (d + 1) // 2
    return 4.0 * v * d**3 + t * v * v


def _cone_columns(A_rows: sp.csr_matrix, where: np.ndarray, within: np.ndarray):
    """A cone's rows of A as a dense t x v array on its nonzero columns, and the node runs of those columns."""
    cols = np.unique(A_rows.indices)
    block = A_rows[:, cols].toarray()
    runs, k = [], 0
    while k < cols.size:
        node, start = int(where[cols[k]]), int(within[cols[k]])
        length = 1
        while k + length < cols.size and where[cols[k + length]] == node and within[cols[k + length]] == start + length:
            length += 1
        runs.append((node, start, length, k))
        k += length
    return block, tuple(runs)


def _cone_groups(psd, node_of: dict, start_of: dict, slacks: dict) -> tuple[_ConeGroup, ...]:
    by_layout: dict[tuple, list] = {}
    for c, l in enumerate(psd):
        elimination = None
        if c in slacks:
            terms, k_terms = _eliminated_terms(l, node_of, start_of)
            elimination = (l.sizes[0], k_terms)
        else:
            terms = _lmi_terms(l, node_of, start_of)
        by_layout.setdefault((l.size, elimination, tuple(t.signature for t in terms)), []).append((c, terms))
    groups = []
    for (d, elimination, _), members in by_layout.items():
        cones = np.array([c for c, _ in members])
        per = list(zip(*[terms for _, terms in members]))  # per term position: that term of every cone
        entries = tuple(_pi_entries(ts[0]) for ts in per)
        v = sum(var.size for var in psd[cones[0]].variables)
        nodes = np.array([[t.node for t in ts] for ts in per], dtype=np.int64).reshape(len(per), len(members))
        starts = np.array([[t.start for t in ts] for ts in per], dtype=np.int64).reshape(len(per), len(members))
        needed = None
        if elimination is not None:
            # under the block-diagonal scaling D, off-diagonal-block and diagonal-block terms
            # do not couple (their traces vanish)
            off_block = [ts[0].rows != ts[0].cols for ts in per]
            needed = lambda i, j: off_block[i] == off_block[j]  # noqa: E731
        pairs, by_terms = _pair_plans(nodes, starts, entries, [ts[0].vec_shape for ts in per], needed=needed)
        coefs = [ts[0].coef for ts in per]
        weights = {
            (i, j): [[2.0 * coefs[i] * coefs[j] * np.outer(w1, w2) for w2, _, _ in entries[j]]
                     for w1, _, _ in entries[i]]
            for i, j in pairs
        }
        dense = math.inf if elimination is not None else len(cones) * _dense_cost(d, v)
        groups.append(
            _ConeGroup(
                cones,
                nodes,
                starts,
                tuple(np.stack([t.left for t in ts]) for ts in per),
                tuple(np.stack([t.right for t in ts]) for ts in per),
                tuple(ts[0] for ts in per),
                entries,
                pairs,
                weights,
                dense < by_terms,
                min(dense, by_terms),
                elimination,
            )
        )
    return tuple(groups)


#: The last plan made: (weak reference to its SDP, the cost constants it was made with, the
#: plan).  The automatic solver choice plans a problem and the structured solve then needs
#: the same plan.
_LAST_PLAN: list = [None, None, None]


def _cost_constants() -> tuple:
    return (GATHER_COST, OUTER_COST, SYMMETRIC_SHARE)


def plan_sdp(sdp: SDP) -> StructuredPlan:
    """Symbolic analysis of ``sdp``: supernodes, border, elimination order, per-cone method, modelled costs.

    The SDP is immutable, so the plan of the last SDP planned is kept (while that SDP lives)
    and returned again for the same object and cost constants: callers share it and must
    not modify it (``dataclasses.replace`` makes a modified copy).
    """
    ref, constants, plan = _LAST_PLAN
    if ref is not None and ref() is sdp and constants == _cost_constants():
        return plan
    plan = _plan(sdp)
    _LAST_PLAN[:] = [weakref.ref(sdp, _forget_plan), _cost_constants(), plan]
    return plan


def _forget_plan(ref) -> None:
    """Drop the kept plan when its SDP is collected."""
    if _LAST_PLAN[0] is ref:
        _LAST_PLAN[:] = [None, None, None]


def _plan(sdp: SDP) -> StructuredPlan:
    psd = [l for l in sdp.lmis if l.size > 1]
    scalar_lmis = [l for l in sdp.lmis if l.size == 1]
    # Incidence: which constraints each variable occurs in.
    incidence: dict[Variable, list] = {v: [] for v in sdp.variables}
    for c, l in enumerate(psd):
        for v in l.variables:
            incidence[v].append(("psd", c))
    rows = [tuple(q.variables) for q in sdp.inequalities] + [tuple(l.variables) for l in scalar_lmis]
    local = [r for r, vs in enumerate(rows) if len(vs) <= 2]
    dense = [r for r, vs in enumerate(rows) if len(vs) > 2]
    for r in local:
        for v in rows[r]:
            incidence[v].append(("row", r))
    border = tuple(v for v in sdp.variables if not incidence[v])
    slacks = {c: v for c, l in enumerate(psd) if (v := _eliminable(l, incidence, c)) is not None}
    eliminated = set(slacks.values())
    groups: dict[tuple, list[Variable]] = {}
    for v in sdp.variables:
        if incidence[v] and v not in eliminated:
            groups.setdefault(tuple(incidence[v]), []).append(v)
    nodes = tuple(tuple(g) for g in groups.values())
    node_of, start_of = {}, {}
    for k, g in enumerate(nodes):
        s = 0
        for v in g:
            node_of[v], start_of[v] = k, s
            s += v.size
    widths = [sum(v.size for v in g) for g in nodes]
    edges = set()
    for l in psd:
        ks = sorted({node_of[v] for v in l.variables if v not in eliminated})
        edges.update((a, b) for a in ks for b in ks if a < b)
    for r in local:
        ks = sorted({node_of[v] for v in rows[r]})
        edges.update((a, b) for a in ks for b in ks if a < b)
    ordering = block_ordering(widths, edges)
    scaling = float(sum(10.0 * l.size**3 for l in psd))
    n_rows = sum(l.size**2 for l in psd)
    memory = 3e8 + 8.0 * (2 * ordering.entries + 6 * n_rows + 4 * sum(v.size for v in sdp.variables) * (len(dense) + 1))
    cone_groups = _cone_groups(psd, node_of, start_of, slacks)
    formation = sum(g.cost for g in cone_groups)
    slack_flops = sum(
        elimination_cost(v.size, sum(u.size for u in psd[c].variables if u is not v)) for c, v in slacks.items()
    )
    return StructuredPlan(
        nodes, ordering, border, len(dense), float(formation), ordering.flops, scaling, float(memory),
        cone_groups, tuple(local), slacks, float(slack_flops),
    )


def _row_map(form: ConicForm) -> tuple[np.ndarray, np.ndarray, dict]:
    """Clarabel row -> CVXOPT row (orthant rows first, PSD cones as full column-major
    matrices whose lower triangle holds the entries) and the factor from scaled svec."""
    m = form.A.shape[0]
    new = np.empty(m, dtype=np.int64)
    factor = np.ones(m)
    n_l = sum(dim for kind, dim in form.cones if kind == "nonneg")
    dims = {"l": n_l, "q": [], "s": []}
    row, l_next, s_next = 0, 0, n_l
    for kind, d in form.cones:
        if kind == "nonneg":
            new[row : row + d] = np.arange(l_next, l_next + d)
            l_next += d
            row += d
            continue
        rws, cols, weight = svec_pattern(d)
        t = rws.size
        new[row : row + t] = s_next + cols + rws * d  # entry (cols, rws) of the lower triangle
        factor[row : row + t] = weight
        dims["s"].append(int(d))
        s_next += d * d
        row += t
    return new, factor, dims


def _lower_weights(dims: dict) -> np.ndarray:
    """Per CVXOPT row: 1 (orthant, PSD diagonal), 2 (strictly lower), 0 (upper triangle)."""
    parts = [np.ones(dims["l"])]
    for d in dims["s"]:
        i, j = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")  # entry (i, j) at i + j d
        parts.append(np.where(i > j, 2.0, np.where(i == j, 1.0, 0.0)).ravel(order="F"))
    return np.concatenate(parts)


def _node_indices(plan: StructuredPlan, form: ConicForm) -> list[np.ndarray]:
    return [
        np.concatenate([np.arange(form.offsets[v], form.offsets[v] + v.size) for v in g]) for g in plan.nodes
    ]


def _add(blocks: dict, key: tuple, rows: slice, cols: slice, value: np.ndarray, widths) -> None:
    blk = blocks.get(key)
    if blk is None:
        blk = blocks[key] = np.zeros((widths[key[0]], widths[key[1]]))
    blk[rows, cols] += value


def _place(blocks: dict, K: np.ndarray, keys: np.ndarray, same_term: bool, pos, widths) -> None:
    """Add ``K[g]`` to the block of ``keys[g]`` = (node u, node v, start in u, start in v): the upper block
    triangle, so a lower block goes in transposed; a diagonal block from two different terms gets both."""
    n1, n2 = K.shape[1:]
    for g in range(K.shape[0]):
        u, v, su, sv = (int(x) for x in keys[g])
        if u == v:
            _add(blocks, (u, u), slice(su, su + n1), slice(sv, sv + n2), K[g], widths)
            if not same_term:
                _add(blocks, (u, u), slice(sv, sv + n2), slice(su, su + n1), K[g].T, widths)
        elif pos[u] < pos[v]:
            _add(blocks, (u, v), slice(su, su + n1), slice(sv, sv + n2), K[g], widths)
        else:
            _add(blocks, (v, u), slice(sv, sv + n2), slice(su, su + n1), K[g].T, widths)


def _outer_form(shared: _SharedBlocks, Pm, Qm, Pp, Qp) -> np.ndarray:
    r"""The pair's block in full vec coordinates, summed over the cones that share it:
    :math:`K[a + r_1b,\ c + r_2e] = \sum P_m[b, c]Q_m[e, a] + P_p[b, e]Q_p[c, a]`, each sum one
    batched product over the ``m`` cones (an outer product when m = 1) and a transposing copy."""
    groups, m = shared.keys.shape[0], shared.m
    c1, r2 = Pm.shape[1:]
    c2, r1 = Qm.shape[1:]

    def summed(P, Q):
        P = P[shared.perm].reshape(groups, m, -1)
        Q = Q[shared.perm].reshape(groups, m, -1)
        return np.swapaxes(P, 1, 2) @ Q

    K = summed(Pm, Qm).reshape(groups, c1, r2, c2, r1).transpose(0, 1, 4, 3, 2).copy()
    K += summed(Pp, Qp).reshape(groups, c1, c2, r2, r1).transpose(0, 1, 4, 2, 3)
    return K.reshape(groups, c1 * r1, c2 * r2)


#: Entries of one slab of the gathered form: rows are processed in slabs of about this
#: size, so that the several passes over each slab stay in the processor's cache (twice as
#: fast as whole arrays on the H2 state-feedback LMI at n = 44, measured).
SLAB_ENTRIES = 1 << 17


#: Up to this many cones, the gathered form loops over the cones and takes the entries of
#: each cone's small matrices through flat indices (5x faster than indexing the stacked
#: arrays when the matrices are large and the cones few, as in a lifted LMI; measured).
FEW_CONES = 8


def _gathered(entries1, entries2, weights, Pm, Qm, Pp, Qp, symmetric: bool) -> np.ndarray:
    r"""The gathered form of a term pair, cone by cone: :math:`K[c, s, u] = \sum w\,(P_m[c, b_s, c_u]
    Q_m[c, e_u, a_s] + P_p[c, b_s, e_u]Q_p[c, c_u, a_s])` over the layers of both terms.

    ``symmetric``: the pair of a term with itself, whose K is symmetric (then :math:`Q_m = P_m`
    and :math:`P_p, Q_p` are symmetric); only the upper triangle is evaluated and mirrored.
    """
    cones, n1, n2 = Pm.shape[0], entries1[0][0].size, entries2[0][0].size
    r2, r1, c2 = Pm.shape[2], Qm.shape[2], Pp.shape[2]
    few = cones <= FEW_CONES
    K = np.zeros((cones, n1, n2))
    slab = max(1, SLAB_ENTRIES // ((1 if few else cones) * n2))
    flat = [M.reshape(cones, -1) for M in (Pm, Qm, Pp, Qp)]
    for l1, (_, a, b) in enumerate(entries1):
        for l2, (_, c, e) in enumerate(entries2):
            w = weights[l1][l2]
            for s0 in range(0, n1, slab):
                rows = slice(s0, s0 + slab)
                cols = slice(s0 if symmetric else 0, n2)
                bs, as_, cu, eu = b[rows, None], a[rows, None], c[None, cols], e[None, cols]
                if few:
                    index = (bs * r2 + cu, eu * r1 + as_, bs * c2 + eu, cu * r1 + as_)
                    for k in range(cones):
                        term = np.take(flat[0][k], index[0])
                        term *= np.take(flat[1][k], index[1])
                        other = np.take(flat[2][k], index[2])
                        other *= np.take(flat[3][k], index[3])
                        term += other
                        term *= w[rows, cols]
                        K[k, rows, cols] += term
                    continue
                term = Pm[:, bs, cu]
                term *= Qm[:, eu, as_]
                other = Pp[:, bs, eu]
                other *= Qp[:, cu, as_]
                term += other
                term *= w[rows, cols]
                K[:, rows, cols] += term
    if symmetric:
        if few:  # a masked copy per cone: 2x faster than fancy indexing on large blocks
            mask = _strict_lower_mask(n1)
            for k in range(cones):
                np.copyto(K[k], K[k].T, where=mask)
        else:  # (and 4x slower on many small ones, measured)
            rows, cols = _strict_lower_indices(n1)
            K[:, rows, cols] = K[:, cols, rows]
    return K


@functools.lru_cache(maxsize=32)
def _strict_lower_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows and columns of the strict lower triangle of an n x n matrix (cached: at n = 990
    forming the indices took as long as the mirrored copy)."""
    return np.tril_indices(n, -1)


@functools.lru_cache(maxsize=32)
def _strict_lower_mask(n: int) -> np.ndarray:
    """Mask of the strict lower triangle of an n x n matrix (cached)."""
    return np.tri(n, k=-1, dtype=bool)


def _group_blocks(group: _ConeGroup, S: np.ndarray, pos, widths, blocks: dict, pairs, lefts=None) -> None:
    r"""Add :math:`[\operatorname{tr}(F_iSF_jS)]` of every cone of ``group`` (S: stacked
    scalings) to the upper blocks (the two trace identities of the module docstring).

    With :math:`M_1[a, b]`, :math:`M_2[c, e]` the entries behind scalars s and u, the
    identities give :math:`H_{su} = 2c_1c_2\,(P_m[b, c]Q_m[e, a] + P_p[b, e]Q_p[c, a])`.  Per
    term pair, the cheaper of two evaluations (:func:`_pair_plans`): gathered elementwise
    products in the variables' own coordinates, cone by cone; or, when several cones add to
    the same block (e.g. the gain variables shared by all vertices of a robust LMI), the
    outer-product form of :func:`_outer_form`, which sums those cones in one product and
    then takes the entries of ``pi``.  No Kronecker product of the matrices is formed.
    ``pairs``: the term pairs (i, j) to add (a share of the work of :class:`_NormalSolver`);
    ``lefts``: the stacked left factors, when they differ from the group's (K N terms).
    """
    T = group.template
    lefts = group.lefts if lefts is None else lefts
    for i, j in pairs:
        t1, L1, R1 = T[i], lefts[i], group.rights[i]
        t2, L2, R2 = T[j], lefts[j], group.rights[j]
        Pm = R1 @ S[:, t1.cols, t2.rows] @ L2
        Qm = R2 @ S[:, t2.cols, t1.rows] @ L1
        Pp = R1 @ S[:, t1.cols, t2.cols] @ np.swapaxes(R2, 1, 2)
        Qp = np.swapaxes(L2, 1, 2) @ S[:, t2.rows, t1.rows] @ L1
        shared = group.pairs[(i, j)][0]
        weights = group.weights[(i, j)]
        K = None
        if shared is not None:
            full = _outer_form(shared, Pm, Qm, Pp, Qp)
            r1, r2 = t1.vec_shape[0], t2.vec_shape[0]
            for l1, (_, a, b) in enumerate(group.entries[i]):
                rows = np.take(full, a + r1 * b, axis=1)
                for l2, (_, c, e) in enumerate(group.entries[j]):
                    term = np.take(rows, c + r2 * e, axis=2)
                    term *= weights[l1][l2]
                    K = term if K is None else K + term
            keys = shared.keys
        else:
            K = _gathered(group.entries[i], group.entries[j], weights, Pm, Qm, Pp, Qp, i == j)
            keys = np.stack([group.nodes[i], group.nodes[j], group.starts[i], group.starts[j]], axis=1)
        _place(blocks, K, keys, i == j, pos, widths)


def _dense_blocks(groups, scalings, columns: dict, pos, widths, blocks: dict) -> None:
    r"""The dense method: :math:`H_c = B_c^TB_c`, :math:`B_c = [\operatorname{svec}(r_c^{-1}F_{c,i}r_c^{-T})]_i`
    (scaled svec, so that inner products are traces), from the cone's rows of A.

    The rows :math:`B_c` of every cone of ``groups`` that fall on the same pair of node runs
    are stacked and multiplied once (e.g. the many small cones of a lifted LMI on one
    Lyapunov matrix): one product and one addition per block instead of one per cone.
    """
    pieces: dict = {}
    for group in groups:
        for c in group.cones:
            block, runs, tri = columns[c]
            r, q, w = tri
            rti = scalings[c]
            d = rti.shape[0]
            F = np.zeros((block.shape[1], d, d))
            F[:, r, q] = block.T * w
            F[:, q, r] = block.T * w
            B = (rti.T @ F @ rti)[:, r, q] / w
            for n1, s1, l1, k1 in runs:
                for n2, s2, l2, k2 in runs:
                    if n1 == n2 or pos[n1] < pos[n2]:
                        pieces.setdefault((n1, s1, l1, n2, s2, l2), []).append((B[k1 : k1 + l1], B[k2 : k2 + l2]))
    for (n1, s1, l1, n2, s2, l2), parts in pieces.items():
        left = parts[0][0] if len(parts) == 1 else np.concatenate([a for a, _ in parts], axis=1)
        right = parts[0][1] if len(parts) == 1 else np.concatenate([b for _, b in parts], axis=1)
        _add(blocks, (n1, n2), slice(s1, s1 + l1), slice(s2, s2 + l2), left @ right.T, widths)


def idle_cores() -> int:
    r"""Cores of this process's CPU set not busy with other work (a core counts as idle when
    other work loads it less than three quarters: the load average of work that has just
    ended decays over a minute or two).

    Other work is the 1-minute load average less this process's own share of it
    (:func:`_own_load`; its threads would otherwise count against themselves and switch
    themselves off).
    """
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    try:
        load = os.getloadavg()[0]
    except (OSError, AttributeError):  # no load average (Windows)
        return 1
    others = max(0.0, load - _own_load())
    return max(1, min(cores, int(cores - others + 0.75)))


#: This process's load estimate: [monotonic time, CPU seconds, share of the load average]
#: at the last call of :func:`_own_load`.
_OWN_LOAD: list = []


def _process_age() -> float | None:
    """Seconds since this process started (Linux /proc), or None where that cannot be read."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = float(f.read().rsplit(")", 1)[1].split()[19])  # field 22, starttime
        with open("/proc/uptime") as f:
            uptime = float(f.read().split()[0])
    except (OSError, IndexError, ValueError):
        return None
    return uptime - start_ticks / os.sysconf("SC_CLK_TCK")


def _own_load() -> float:
    r"""This process's share of the 1-minute load average (:func:`idle_cores`).

    The load average follows :math:`\ell \leftarrow \ell e^{-\Delta t/60} + n(1 -
    e^{-\Delta t/60})` (n busy threads); the same average is kept of this process's CPU rate
    between calls, started from its mean rate since it began (1 where its start time cannot
    be read: the previous assumption, one busy core).
    """
    now, busy = time.monotonic(), os.times()
    cpu = busy.user + busy.system
    if not _OWN_LOAD:
        age = _process_age()
        own = 1.0 if age is None else (cpu / age) * (1.0 - math.exp(-age / 60.0)) if age > 0 else 0.0
    else:
        then, cpu_then, own = _OWN_LOAD
        dt = now - then
        if dt > 0.0:
            decay = math.exp(-dt / 60.0)
            own = own * decay + (cpu - cpu_then) / dt * (1.0 - decay)
    _OWN_LOAD[:] = [now, cpu, own]
    return own


def _formation(plan: StructuredPlan, scalings: list, columns: dict, reductions: dict) -> dict:
    """The upper blocks of the normal matrix from every PSD cone (orthant rows aside).

    The work -- the cones of the dense method, and the term pairs of each other cone group --
    is split into as many shares of about equal modelled cost as :func:`idle_cores` allows,
    each formed by a thread into blocks of its own (the NumPy products release the
    interpreter lock), then summed.  ``reductions``: per group with an eliminated slack
    (by id), its :class:`lmi.backends.slack_elimination.Reduction` -- the group is formed
    with the scaling D and the K N terms' left factors K L.
    """
    o = plan.ordering
    pos, widths = o.position, o.widths
    dense = tuple(g for g in plan.cone_groups if g.dense)
    tasks = [(sum(g.cost for g in dense), dense, None)] if dense else []
    for group in plan.cone_groups:
        if not group.dense:
            tasks.extend((cost, group, pair) for pair, (_, cost) in group.pairs.items())
    shares = [[] for _ in range(min(idle_cores(), len(tasks)) or 1)]
    loads = [0.0] * len(shares)
    for cost, group, pair in sorted(tasks, key=lambda t: -t[0]):
        k = loads.index(min(loads))
        shares[k].append((group, pair))
        loads[k] += cost

    stacked, lefts = {}, {}  # per term-method group: its cones' S = r r^T, stacked; left factors
    for group in plan.cone_groups:
        if group.dense:
            continue
        red = reductions.get(id(group))
        if red is None:
            R = np.stack([scalings[c] for c in group.cones])
            stacked[id(group)] = R @ np.swapaxes(R, 1, 2)
            lefts[id(group)] = group.lefts
        else:
            stacked[id(group)] = red.D
            k_terms = group.elimination[1]
            lefts[id(group)] = tuple(red.K @ L if i in k_terms else L for i, L in enumerate(group.lefts))

    def form(share) -> dict:
        blocks: dict = {}
        for group, pair in share:
            if pair is None:
                _dense_blocks(group, scalings, columns, pos, widths, blocks)
            else:
                _group_blocks(group, stacked[id(group)], pos, widths, blocks, (pair,), lefts[id(group)])
        return blocks

    if len(shares) == 1:
        return form(shares[0])
    with ThreadPoolExecutor(max_workers=len(shares)) as pool:
        parts = list(pool.map(form, shares))
    blocks = parts[0]
    for part in parts[1:]:
        for key, value in part.items():
            if key in blocks:
                blocks[key] += value
            else:
                blocks[key] = value
    return blocks


def _outer_index(ia, ib):
    """Index of the block ia x ib (each a slice or an index array)."""
    if isinstance(ia, slice) and isinstance(ib, slice):
        return ia, ib
    as_array = lambda i: np.arange(i.start, i.stop) if isinstance(i, slice) else i  # noqa: E731
    return np.ix_(as_array(ia), as_array(ib))


class _NormalSolver:
    """Factor of the normal matrix at one scaling W, with the eliminated slacks, the dense rows
    and the border."""

    def __init__(self, plan: StructuredPlan, W: dict, data: _Data):
        o = plan.ordering
        pos, widths = o.position, o.widths
        scalings = [np.array(r) for r in W["rti"]]
        self.slacks = []  # (SlackCones, Reduction) per group with an eliminated slack
        reductions = {}
        for group, cones in zip((g for g in plan.cone_groups if g.elimination is not None), data.slacks):
            R = np.stack([scalings[c] for c in group.cones])
            red = slack_elimination.reduction(R @ np.swapaxes(R, 1, 2), group.elimination[0])
            reductions[id(group)] = red
            self.slacks.append((cones, red))
        blocks = _formation(plan, scalings, data.columns, reductions)
        dl = np.array(W["d"]).ravel()
        for r, parts in data.local:
            w = 1.0 / dl[r] ** 2
            for a, ia, va in parts:
                for b, ib, vb in parts:
                    if pos[a] <= pos[b]:
                        blk = blocks.get((a, b))
                        if blk is None:
                            blk = blocks[(a, b)] = np.zeros((widths[a], widths[b]))
                        blk[_outer_index(ia, ib)] += w * np.outer(va, vb)
        try:
            # BLAS threads only on an idle machine: OpenBLAS threads wait actively, and on a core
            # that other work also uses they made a whole solve 2.6x slower (measured)
            with threadpool_limits(limits=idle_cores(), user_api="blas"):
                self.factor = BlockCholesky(o, blocks)
        except np.linalg.LinAlgError as exc:
            raise ArithmeticError(f"normal matrix not positive definite ({exc})") from None
        self.node_idx, self.border_idx, self.n = data.node_idx, data.border_idx, data.n
        self.dense = data.dense
        if self.dense is not None:
            rows, U = self.dense
            self.Uy = U.copy()
            self.Uy[self.border_idx] = 0.0
            self.Uz = U[self.border_idx]
            self.Zy = self._sparse_solve(self.Uy)
            core = np.diag(dl[rows] ** 2) + self.Uy.T @ self.Zy
            nz = self.border_idx.size
            small = np.zeros((len(rows) + nz, len(rows) + nz))
            small[: len(rows), : len(rows)] = -core
            small[: len(rows), len(rows) :] = self.Uz.T
            small[len(rows) :, : len(rows)] = self.Uz
            self.small = sla.lu_factor(small)
            self.n_dense = len(rows)

    def _sparse_solve(self, r: np.ndarray) -> np.ndarray:
        """:math:`H_0^{-1}r` (H without the dense rows) on the nodes and the eliminated slacks;
        zero on the border.  ``r``: (n,) or (n, k), the k columns in one factor solve."""
        R = np.array(r, dtype=float).reshape(self.n, -1)
        slack_parts = []
        for cones, red in self.slacks:
            xw = [cones.slack_solve(red, R[:, j]) for j in range(R.shape[1])]
            for j, part in enumerate(xw):
                R[:, j] -= cones.coupling(red, part)
            slack_parts.append(xw)
        xy = self.factor.solve({k: R[idx] for k, idx in enumerate(self.node_idx)})
        X = np.zeros_like(R)
        for k, idx in enumerate(self.node_idx):
            X[idx] = xy[k]
        for (cones, red), xw in zip(self.slacks, slack_parts):
            for j, part in enumerate(xw):
                cones.scatter(X[:, j], part - cones.back(red, X[:, j]))
        return X.reshape(np.shape(r))

    def solve(self, r: np.ndarray) -> np.ndarray:
        if self.dense is None:
            return self._sparse_solve(r)
        ry = r.copy()
        ry[self.border_idx] = 0.0
        x = self._sparse_solve(ry)
        rhs = np.concatenate([-(self.Uy.T @ x), r[self.border_idx]])
        wz = sla.lu_solve(self.small, rhs)
        x -= self.Zy @ wz[: self.n_dense]
        x[self.border_idx] = wz[self.n_dense :]
        return x


@dataclass(frozen=True)
class _Data:
    """The CVXOPT data of a :class:`ConicForm` and what the KKT solver needs besides W."""

    G: sp.coo_matrix
    h: np.ndarray
    dims: dict
    new: np.ndarray
    factor: np.ndarray
    local: list  # orthant rows on at most two variables: (row, [(node, positions (slice or array), values)])
    dense: tuple | None  # (rows, U) of the dense orthant rows
    node_idx: list  # scalars of each node
    border_idx: np.ndarray  # scalars of the border variables
    columns: dict  # dense-method cones: (A_c, node runs, svec pattern)
    n: int  # scalar unknowns
    slacks: tuple  # SlackCones per group with an eliminated slack, in plan.cone_groups order


def _prepare(form: ConicForm, plan: StructuredPlan) -> _Data:
    new, factor, dims = _row_map(form)
    A = form.A.tocoo()
    mG = dims["l"] + sum(d * d for d in dims["s"])
    n = form.q.size
    G = sp.coo_matrix((A.data * factor[A.row], (new[A.row], A.col)), shape=(mG, n))
    h = np.zeros(mG)
    h[new] = form.b * factor
    Acsr = form.A.tocsr()
    Al = Acsr[np.nonzero(new < dims["l"])[0]]
    node_idx = _node_indices(plan, form)
    where = np.full(n, -1, dtype=np.int64)
    within = np.zeros(n, dtype=np.int64)
    for k, idx in enumerate(node_idx):
        where[idx] = k
        within[idx] = np.arange(idx.size)
    local = []
    for r in plan.local_rows:
        g = Al.getrow(r)
        parts = []
        for k in np.unique(where[g.indices]):
            sel = where[g.indices] == k
            at = within[g.indices[sel]]
            # a slice when the row covers a contiguous run of the node (a whole Lyapunov
            # matrix): its outer product is then added without fancy indexing
            contiguous = np.all(np.diff(at) == 1)
            parts.append((int(k), slice(int(at[0]), int(at[-1]) + 1) if contiguous else at, g.data[sel]))
        local.append((r, parts))
    dense_rows = [r for r in range(dims["l"]) if r not in set(plan.local_rows)]
    dense = (dense_rows, Al[dense_rows].toarray().T) if dense_rows else None
    border_idx = (
        np.concatenate([np.arange(form.offsets[v], form.offsets[v] + v.size) for v in plan.border])
        if plan.border else np.zeros(0, dtype=np.int64)
    )
    psd_rows = [(first, d) for first, d, is_psd in form.lmi_rows if is_psd]
    columns = {}
    for group in plan.cone_groups:
        for c in group.cones if group.dense else ():
            first, d = psd_rows[c]
            pattern = svec_pattern(d)
            block, runs = _cone_columns(Acsr[first : first + pattern[0].size], where, within)
            columns[c] = (block, runs, pattern)
    slacks = []
    for group in plan.cone_groups:
        if group.elimination is not None:
            rows, cols = [], []
            for c in group.cones:
                first, d = psd_rows[c]
                rows.append(Acsr[first : first + d * (d + 1) // 2])
                v = plan.slacks[int(c)]
                cols.append(np.arange(form.offsets[v], form.offsets[v] + v.size))
            slacks.append(slack_elimination.slack_cones(rows, cols, group.elimination[0], psd_rows[group.cones[0]][1]))
    return _Data(G, h, dims, new, factor, local, dense, node_idx, border_idx, columns, n, tuple(slacks))


def solve_structured(form: ConicForm, plan: StructuredPlan, options: dict | None = None) -> ConicRun:
    """Solve ``form`` with ``cvxopt.solvers.conelp`` and the structured KKT solver.

    Parameters
    ----------
    form : ConicForm
        From :func:`lmi.backends.sparse_clarabel.compile_sdp`.
    plan : StructuredPlan
        From :func:`plan_sdp` called with ``form``.
    options : dict, optional
        ``conelp`` options overriding :data:`DEFAULT_OPTIONS`.

    Raises
    ------
    ValueError
        An unknown option.
    ImportError
        CVXOPT is not installed.
    """
    import cvxopt
    from cvxopt import blas, misc, solvers

    opts = dict(DEFAULT_OPTIONS)
    for key, value in (options or {}).items():
        if key not in ("abstol", "reltol", "feastol", "maxiters", "refinement", "show_progress"):
            raise ValueError(f"unknown conelp option {key!r}")
        opts[key] = value
    opts.setdefault("show_progress", False)
    t0 = time.perf_counter()
    data = _prepare(form, plan)
    new, factor, dims, n = data.new, data.factor, data.dims, form.q.size
    mG = dims["l"] + sum(d * d for d in dims["s"])
    # G as a function (``conelp`` accepts one): building a cvxopt.spmatrix from millions of
    # triplets takes longer than the solve.  Products with G^T see only the lower triangles
    # of the PSD blocks, off-diagonal entries twice (CVXOPT's convention, its misc.sgemv).
    Gcsr, GTcsr = data.G.tocsr(), data.G.T.tocsr()
    weight = _lower_weights(dims)

    def G(x, y, alpha=1.0, beta=0.0, trans="N"):
        xa = np.array(x).ravel()
        r = Gcsr @ xa if trans == "N" else GTcsr @ (weight * xa)
        y[:] = cvxopt.matrix(alpha * r + beta * np.array(y).ravel()) if beta else cvxopt.matrix(alpha * r)

    def kktsolver(W):
        normal = _NormalSolver(plan, W, data)

        def once(bx, bz):
            v = cvxopt.matrix(bz)
            misc.scale(v, W, trans="T", inverse="I")
            misc.scale(v, W, inverse="I")
            r = cvxopt.matrix(bx)
            G(v, r, trans="T", beta=1.0)
            ux = cvxopt.matrix(normal.solve(np.array(r).ravel()))
            wz = cvxopt.matrix(bz)
            G(ux, wz, alpha=1.0, beta=-1.0)
            misc.scale(wz, W, trans="T", inverse="I")
            return ux, wz

        def residual(bx, bz, ux, wz):
            uz = cvxopt.matrix(wz)
            misc.scale(uz, W, inverse="I")
            rx = cvxopt.matrix(bx)
            G(uz, rx, trans="T", alpha=-1.0, beta=1.0)
            rz = cvxopt.matrix(wz)
            misc.scale(rz, W, trans="T")
            G(ux, rz, alpha=-1.0, beta=1.0)
            rz += bz
            return rx, rz

        def f(x, y, z):
            bx, bz = cvxopt.matrix(x), cvxopt.matrix(z)
            scale = max(blas.nrm2(bx), blas.nrm2(bz), 1e-300)
            ux, wz = once(bx, bz)
            for _ in range(REFINEMENT_STEPS):
                rx, rz = residual(bx, bz, ux, wz)
                if max(blas.nrm2(rx), blas.nrm2(rz)) <= REFINEMENT_TOL * scale:
                    break
                dx, dz = once(rx, rz)
                ux += dx
                wz += dz
            x[:] = ux
            z[:] = wz

        return f

    # Single-threaded BLAS (the block factor alone may use the idle cores, _NormalSolver): the
    # many small products of the path cost more in synchronization than they gain (Cholesky of
    # a 300 x 300 block 20x, of 990 x 990 5x slower threaded on two loaded cores, measured).
    with threadpool_limits(limits=1, user_api="blas"):
        sol = solvers.conelp(cvxopt.matrix(form.q), G, cvxopt.matrix(data.h), dims, kktsolver=kktsolver, options=opts)
    elapsed = time.perf_counter() - t0
    status = str(sol["status"])
    x = np.array(sol["x"]).ravel() if sol["x"] is not None else np.full(n, math.nan)
    zc = np.array(sol["z"]).ravel() if sol["z"] is not None else np.full(mG, math.nan)
    z = zc[new] / factor
    info = {
        key: float(sol[name]) if sol.get(name) is not None else math.nan
        for key, name in (("gap", "gap"), ("gap_rel", "relative gap"), ("res_primal", "primal infeasibility"),
                          ("res_dual", "dual infeasibility"))
    }
    pobj = sol.get("primal objective")
    dobj = sol.get("dual objective")
    return ConicRun(
        status=status,
        x=x,
        z=z,
        objective=(float(pobj) if pobj is not None else math.nan) + form.objective_constant,
        dual_objective=(float(dobj) if dobj is not None else math.nan) + form.objective_constant,
        iterations=int(sol.get("iterations") or 0),
        solve_time_s=elapsed,
        info=info,
    )
