"""LMI formulations, synthesis, certificates and solver back ends for periodic systems.

Layers, lowest first (see ARCHITECTURE.md):

* :mod:`lmi.errors`, :mod:`lmi.problem` -- typed errors; LMI problems as data (variables,
  affine matrix expressions, SDPs);
* :mod:`lmi.formulations` -- the LMIs as written in the papers, as data: periodic
  Lyapunov, H2 analysis and state feedback (cyclic, lifted, segmented:
  ``state_feedback``), robust polytopic (``robust``), dynamic output feedback
  (``output_feedback``), the convex step of static output feedback
  (``static_output_feedback``), control-variance bounds (``control_variance``),
  H-infinity and mixed H2/H-infinity state feedback and closed-loop multiplier regions
  (``hinf``);
* :mod:`lmi.backends` -- direct sparse Clarabel (default), and Clarabel, CVXOPT and SCS
  through cvxpy, with a memory guard before every interior-point solve;
* :mod:`lmi.design` -- the drivers: choose a formulation (``selection``), build it, solve
  it, recover the controller and certify it independently (closed-loop Floquet
  multipliers, H2 from a periodic Lyapunov equation); results are
  :class:`~lmi.design.result.LMIDesignResult`.

Conventions are DESIGN.md's: ``u = K x``, discrete H2 norms summed over the period.
"""

from lmi.backends.solvers import SOLVERS, solve_sdp
from lmi.design.box_check import BoxCheck, check_box
from lmi.design.constrained import control_variance_state_feedback
from lmi.design.hinf import (
    HinfCertificate,
    HinfDesignResult,
    h2_state_feedback_in_region,
    hinf_state_feedback,
    mixed_h2_hinf_state_feedback,
)
from lmi.design.hinf_output_feedback import hinf_output_feedback
from lmi.design.output_feedback import lmi_output_feedback
from lmi.design.result import ControlVarianceCertificate, LMIDesignResult, VertexCertificate
from lmi.design.robust import robust_state_feedback
from lmi.design.sampled_data import sampled_data_plant
from lmi.design.selection import FormulationChoice, choose_state_feedback_formulation
from lmi.design.state_feedback import lmi_state_feedback
from lmi.design.static_output_feedback import lmi_static_output_feedback, multimodel_static_output_feedback
from lmi.errors import InaccurateSolveError, InfeasibleLMIError, ProblemTooLargeError
from lmi.formulations.control_variance import ControlVarianceLMI, control_variance_lmi
from lmi.formulations.hinf import (
    HinfStateFeedbackLMI,
    MixedH2HinfLMI,
    hinf_state_feedback_lmi,
    mixed_h2_hinf_lmi,
    multiplier_region_lmis,
)
from lmi.formulations.output_feedback import OutputFeedbackLMI, output_feedback_lmi
from lmi.formulations.robust import RobustStateFeedbackLMI, robust_state_feedback_lmi
from lmi.formulations.state_feedback import (
    StateFeedbackDualLMI,
    StateFeedbackRiccatiLMI,
    state_feedback_dual_lmi,
    state_feedback_riccati_lmi,
)
from lmi.formulations.static_output_feedback import SOFStepLMI, multimodel_sof_lmi

__all__ = [
    # certified designs (lmi.design)
    "lmi_state_feedback",
    "lmi_output_feedback",
    "lmi_static_output_feedback",
    "multimodel_static_output_feedback",
    "robust_state_feedback",
    "control_variance_state_feedback",
    "hinf_state_feedback",
    "hinf_output_feedback",
    "mixed_h2_hinf_state_feedback",
    "h2_state_feedback_in_region",
    "HinfDesignResult",
    "HinfCertificate",
    "choose_state_feedback_formulation",
    "FormulationChoice",
    "LMIDesignResult",
    "VertexCertificate",
    "ControlVarianceCertificate",
    "check_box",
    "BoxCheck",
    "sampled_data_plant",
    # the LMIs as data (lmi.formulations)
    "state_feedback_riccati_lmi",
    "StateFeedbackRiccatiLMI",
    "state_feedback_dual_lmi",
    "StateFeedbackDualLMI",
    "robust_state_feedback_lmi",
    "RobustStateFeedbackLMI",
    "output_feedback_lmi",
    "OutputFeedbackLMI",
    "control_variance_lmi",
    "ControlVarianceLMI",
    "multimodel_sof_lmi",
    "hinf_state_feedback_lmi",
    "HinfStateFeedbackLMI",
    "mixed_h2_hinf_lmi",
    "MixedH2HinfLMI",
    "multiplier_region_lmis",
    "SOFStepLMI",
    # solving (lmi.backends) and errors
    "solve_sdp",
    "SOLVERS",
    "InfeasibleLMIError",
    "InaccurateSolveError",
    "ProblemTooLargeError",
]
