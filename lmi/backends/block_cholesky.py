r"""Sparse symmetric positive-definite systems with dense blocks: ordering and block Cholesky.

The normal (Schur-complement) matrix of an interior-point iteration on an LMI problem,

.. math::

    H = \sum_c \mathcal A_c^T\,(W_c^TW_c)^{-1}\,\mathcal A_c,

has a dense block :math:`H_{UV}` for every pair of matrix variables (U, V) that occur in a
common cone c, and zero blocks elsewhere.  For a periodic LMI a cone couples only the
variables of steps k and k+1, so the block graph is a ring of steps with step-local
variables hanging off it.  Eliminating, greedily, the node of least elimination cost
:math:`s^3/3 + s^2f + sf^2` (s its width, f the width of its current neighbours; a
minimum-degree ordering weighted by block widths, George & Liu 1989), or the node of
least neighbour width per own width, and keeping the cheaper order, removes the
step-local variables first and then factors the ring of steps, which is the block-cyclic
factorization of the ring (fill only along the ring and into its last blocks).  Greedy
orders are myopic -- on the robust LMI the least-cost rule eliminates the Lyapunov
matrices before the gain variables that couple them and pays 4x the flops of the ring --
hence the second rule.

:func:`block_ordering` is the symbolic phase (done once per problem);
:class:`BlockCholesky` the numeric factorization :math:`H = U^TU` with dense blocks
:math:`U_{kj}` (j a later neighbour of k) and the triangular solves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.blas import dsyrk, dtrsm
from scipy.linalg.lapack import dpotrf, dtrtrs

__all__ = ["BlockOrdering", "block_ordering", "elimination_cost", "supernodes", "BlockCholesky"]


@dataclass(frozen=True)
class BlockOrdering:
    """Elimination order of a block graph and the filled structure.

    Attributes
    ----------
    order : tuple of int
        Nodes in elimination order.
    position : tuple of int
        ``position[node]`` = its index in ``order``.
    later : tuple of tuple of int
        ``later[node]``: its neighbours eliminated after it in the filled graph (the
        nonzero off-diagonal blocks of its row of U), in elimination order.
    widths : tuple of int
        Scalar width of each node.
    flops : float
        Flops of one numeric factorization.
    entries : int
        Scalars stored in the factor.
    """

    order: tuple[int, ...]
    position: tuple[int, ...]
    later: tuple[tuple[int, ...], ...]
    widths: tuple[int, ...]
    flops: float
    entries: int


def elimination_cost(s: float, f: float) -> float:
    """Flops of eliminating a node of width s whose neighbours have total width f:
    :math:`s^3/3` (its Cholesky factor) + :math:`s^2f` (the triangular solve) + :math:`sf^2`
    (the update of the neighbour block)."""
    return s**3 / 3 + s * s * f + s * f * f


#: Greedy scores tried by :func:`block_ordering` (s: width of the node, f: width of its
#: neighbours): the elimination cost, and the neighbour width per eliminated scalar.
SCORES = {
    "cost": elimination_cost,
    "degree per width": lambda s, f: f / s,
}


def block_ordering(widths, edges) -> BlockOrdering:
    """The cheapest of the greedy elimination orders of :data:`SCORES` (module docstring).

    Parameters
    ----------
    widths : sequence of int
        Scalar width of each node (block size).
    edges : iterable of (int, int)
        Pairs of nodes with a nonzero block between them.
    """
    widths = tuple(int(w) for w in widths)
    edges = list(edges)
    return min((_greedy(widths, edges, score) for score in SCORES.values()), key=lambda o: o.flops)


def _greedy(widths: tuple[int, ...], edges, score) -> BlockOrdering:
    n = len(widths)
    adj = [set() for _ in range(n)]
    for a, b in edges:
        if a != b:
            adj[a].add(b)
            adj[b].add(a)
    alive = set(range(n))
    order, later_sets = [], [None] * n
    key = [score(widths[k], sum(widths[j] for j in adj[k])) for k in range(n)]
    flops, entries = 0.0, 0
    while alive:
        k = min(alive, key=lambda v: (key[v], v))
        nbrs = adj[k]
        f = sum(widths[j] for j in nbrs)
        flops += elimination_cost(widths[k], f)
        entries += widths[k] * (widths[k] + 1) // 2 + widths[k] * f
        order.append(k)
        later_sets[k] = set(nbrs)
        alive.remove(k)
        for j in nbrs:
            adj[j].discard(k)
            adj[j].update(nbrs - {j})
        for j in nbrs:
            key[j] = score(widths[j], sum(widths[i] for i in adj[j]))
        adj[k] = set()
    position = [0] * n
    for p, k in enumerate(order):
        position[k] = p
    later = tuple(tuple(sorted(later_sets[k], key=lambda j: position[j])) for k in range(n))
    return BlockOrdering(tuple(order), tuple(position), later, widths, float(flops), int(entries))


#: Widest run of mutually independent nodes amalgamated by :func:`supernodes` (their joint
#: block is factored densely, which costs more than separate factors as it widens).
SMALL_RUN = 64


def supernodes(ordering: BlockOrdering) -> tuple[tuple[int, ...], ...]:
    """Runs of nodes, consecutive in elimination order, that factor as one dense block.

    Node k joins the run of the node eliminated just before it, j, when k is j's first later
    neighbour and the rest of j's later neighbours are exactly k's (the fundamental
    supernodes of the filled graph; e.g. the vertex Lyapunov matrices of one step of a
    robust LMI); or when k and j are not adjacent and have the same later neighbours (e.g.
    the scalar cost slacks of a cyclic LMI that all border one Lyapunov matrix), up to a run
    of :data:`SMALL_RUN` scalars: their joint diagonal block is block diagonal and stays so,
    and one update of the neighbour block replaces one per node.  Factoring a run at once gives the same factor with
    fewer, larger BLAS calls.
    """
    runs: list[list[int]] = []
    widths = ordering.widths
    for k in ordering.order:
        if runs:
            j = runs[-1][-1]
            later = ordering.later[j]
            if later and later[0] == k and later[1:] == ordering.later[k]:
                runs[-1].append(k)
                continue
            independent = later == ordering.later[k] and all(ordering.later[i] == later for i in runs[-1])
            if later and independent and sum(widths[i] for i in runs[-1]) + widths[k] <= SMALL_RUN:
                runs[-1].append(k)
                continue
        runs.append([k])
    return tuple(tuple(r) for r in runs)


class BlockCholesky:
    r""":math:`H = U^TU` of a block-sparse SPD matrix on a :class:`BlockOrdering`.

    The nodes are factored by supernodes (:func:`supernodes`).  Supernode k in elimination
    order: :math:`H_{kk} = R_k^TR_k` (LAPACK ``potrf``, upper),
    :math:`U_k = R_k^{-T}[H_{kj}]_{j\in\text{later}(k)}` (one ``trsm``) and the update
    :math:`H_{jl} \mathrel{-}= (U_k^TU_k)_{jl}` of its later neighbours (one ``syrk``: the
    update is symmetric, so only its upper triangle is formed -- half the flops of a general
    product).  Only the upper triangles of the diagonal blocks are read.  The triangular
    solves call LAPACK ``trtrs`` directly: a ring of a few hundred small nodes makes the
    checking wrapper of :func:`scipy.linalg.solve_triangular` cost more than the solves.

    Parameters
    ----------
    ordering : BlockOrdering
    blocks : dict
        ``(a, b) -> ndarray`` of shape ``(widths[a], widths[b])`` with
        ``position[a] <= position[b]``: the upper block triangle of H (in elimination
        order); missing blocks are zero.  Overwritten by the factor.

    Raises
    ------
    numpy.linalg.LinAlgError
        H is not (numerically) positive definite.
    """

    def __init__(self, ordering: BlockOrdering, blocks: dict):
        self.ordering = ordering
        self.supernodes = supernodes(ordering)
        widths = ordering.widths
        #: per supernode (by index): R, U = R^{-T} [H_kj ...] over its later neighbours, the
        #: member offsets and the neighbour column offsets
        self._R, self._U, self._members, self._offsets = [], [], [], []
        for run in self.supernodes:
            members = np.concatenate([[0], np.cumsum([widths[k] for k in run])]).astype(int)
            nbrs = ordering.later[run[-1]]
            offsets = np.concatenate([[0], np.cumsum([widths[j] for j in nbrs])]).astype(int)
            D = np.zeros((members[-1], members[-1]), order="F")
            Hk = np.zeros((members[-1], offsets[-1]), order="F")
            for a, k in enumerate(run):
                rows = slice(members[a], members[a + 1])
                for b in range(a, len(run)):
                    Hkj = blocks.pop((k, run[b]), None)
                    if Hkj is not None:
                        D[rows, members[b] : members[b + 1]] = Hkj
                for c, j in enumerate(nbrs):
                    Hkj = blocks.pop((k, j), None)
                    if Hkj is not None:
                        Hk[rows, offsets[c] : offsets[c + 1]] = Hkj
            R, info = dpotrf(D, lower=0, clean=1, overwrite_a=1)
            if info != 0:
                raise np.linalg.LinAlgError(f"block {run[0]} of the normal matrix is not positive definite")
            self._R.append(R)
            self._members.append(members)
            self._offsets.append(offsets)
            if not nbrs:
                self._U.append(np.zeros((members[-1], 0)))
                continue
            # one triangular solve and one symmetric rank-k update per supernode (not one per
            # neighbour pair): large BLAS calls instead of thousands of small ones
            U = dtrsm(1.0, R, Hk, lower=0, trans_a=1, overwrite_b=1)
            self._U.append(U)
            S = dsyrk(1.0, U, trans=1, lower=0)
            for a, j1 in enumerate(nbrs):
                ra = slice(offsets[a], offsets[a + 1])
                for b in range(a, len(nbrs)):
                    # nbrs are in elimination order, so (j1, nbrs[b]) is an upper block
                    key = (j1, nbrs[b])
                    upd = S[ra, offsets[b] : offsets[b + 1]]
                    if key in blocks:
                        blocks[key] -= upd
                    else:
                        blocks[key] = -upd

    def solve(self, rhs: dict) -> dict:
        """Solve :math:`Hx = r` for ``rhs`` = node -> array (widths[node], ...); returns x likewise."""
        o = self.ordering
        r = {k: np.array(v, dtype=float, copy=True) for k, v in rhs.items()}
        y = []
        for s, run in enumerate(self.supernodes):
            rs = r[run[0]] if len(run) == 1 else np.concatenate([r[k] for k in run], axis=0)
            ys = dtrtrs(self._R[s], rs, lower=0, trans=1)[0]
            y.append(ys)
            nbrs, off = o.later[run[-1]], self._offsets[s]
            if nbrs:
                t = self._U[s].T @ ys
                for a, j in enumerate(nbrs):
                    r[j] -= t[off[a] : off[a + 1]]
        x = {}
        for s in range(len(self.supernodes) - 1, -1, -1):
            run, v = self.supernodes[s], y[s]
            nbrs = o.later[run[-1]]
            if nbrs:
                v = v - self._U[s] @ np.concatenate([x[j] for j in nbrs], axis=0)
            xs = dtrtrs(self._R[s], v, lower=0, trans=0)[0]
            m = self._members[s]
            for a, k in enumerate(run):
                x[k] = xs[m[a] : m[a + 1]]
        return x
