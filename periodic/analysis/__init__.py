"""Analysis of periodic systems: Floquet multipliers, H2 norms, balancing.

* :mod:`periodic.analysis.floquet` -- multipliers, exponents, stability classification;
* :mod:`periodic.analysis.h2` -- discrete and continuous H2 norms from periodic gramians;
* :mod:`periodic.analysis.hinf` -- H∞ norms with proved brackets [lower, upper], peak gains;
* :mod:`periodic.analysis.balancing` -- periodic balanced truncation.
"""
