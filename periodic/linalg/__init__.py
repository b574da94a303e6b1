"""Numerical kernels of periodic systems: the lowest layer.

* :mod:`periodic.linalg.expm` -- batched matrix exponentials;
* :mod:`periodic.linalg.transition` -- transition-matrix factors (sixth-order Magnus, step
  doubling, breakpoints, located jumps and adaptive bisection);
* :mod:`periodic.linalg.periodic_schur` -- periodic Schur decomposition and reordering;
* :mod:`periodic.linalg.reduction` -- orthogonal reduction of periodic pencils;
* :mod:`periodic.linalg.monodromy` -- eigenvalues of monodromy products from their factors,
  and the one factor-grid builder (:func:`periodic.linalg.monodromy.factor_grid`).

Imports only :mod:`periodic.errors` and :mod:`periodic.validation`.
"""
