"""Time-domain simulation of periodic systems.

* :mod:`periodic.simulation.discrete` -- forced and white-noise responses, discrete time;
* :mod:`periodic.simulation.continuous` -- the same for continuous systems (exact sampling).
"""
