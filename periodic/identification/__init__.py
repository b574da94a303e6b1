"""Periodic subspace identification and its excitation signals.

* :mod:`periodic.identification.subspace` -- periodic subspace identification;
* :mod:`periodic.identification.excitation` -- multisines, filtered noise, harmonic filters.
"""
