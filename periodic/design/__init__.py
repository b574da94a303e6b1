"""Certified periodic controller designs (Riccati and gradient based).

* :mod:`periodic.design.certificate` -- the design result and its independent certificate;
* :mod:`periodic.design.h2_feedback` -- H2 state feedback, Kalman filter, H2 compensator;
* :mod:`periodic.design.static_output_feedback` -- static periodic output feedback
  (Varga & Pieters 1998 gradient on two periodic Lyapunov equations).
"""
