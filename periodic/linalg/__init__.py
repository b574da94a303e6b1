"""Numerical kernels of periodic systems: the lowest layer.

* :mod:`periodic.linalg.expm` -- batched matrix exponentials;
* :mod:`periodic.linalg.transition` -- transition-matrix factors (sixth-order Magnus);
* :mod:`periodic.linalg.periodic_schur` -- periodic Schur decomposition and reordering;
* :mod:`periodic.linalg.reduction` -- orthogonal reduction of periodic pencils;
* :mod:`periodic.linalg.monodromy` -- eigenvalues of monodromy products from their factors.

Imports only :mod:`periodic.errors` and :mod:`periodic.validation`.
"""
