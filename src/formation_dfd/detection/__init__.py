"""Fault detection: the simplified neighbour model, the first-order example and the
detectability figures of Sec. III (Eqs. (1), (4)-(12), (17)-(19), (25)-(27)).

The public names are re-exported here; the modules are ``model``, ``first_order``,
``detectability`` and ``team``.
"""

from formation_dfd.detection.detectability import (
    hinf_norm,
    hinf_norm_first_order,
    lambda_h_first_order,
    min_detectable_fault,
    min_singular_value,
    sliding_rms,
    step_rms,
    step_rms_matrix,
    threshold,
    window_rms,
)
from formation_dfd.detection.first_order import (
    FirstOrderFigures,
    FirstOrderParams,
    ParameterError,
    error_transfer,
    figures,
    simulate,
)
from formation_dfd.detection.model import (
    SEC_IV_VEHICLES,
    AxisModel,
    ParameterBox,
    check_minimum_phase,
)
from formation_dfd.detection.team import (
    ObserverDesign,
    TeamFigures,
    detectable_fault_bound,
    luenberger_design,
    paper_printed_design,
    string_figures,
    team_figures,
)

__all__ = [
    "SEC_IV_VEHICLES",
    "AxisModel",
    "FirstOrderFigures",
    "FirstOrderParams",
    "ObserverDesign",
    "ParameterBox",
    "ParameterError",
    "TeamFigures",
    "check_minimum_phase",
    "detectable_fault_bound",
    "error_transfer",
    "figures",
    "hinf_norm",
    "hinf_norm_first_order",
    "lambda_h_first_order",
    "luenberger_design",
    "min_detectable_fault",
    "min_singular_value",
    "paper_printed_design",
    "simulate",
    "sliding_rms",
    "step_rms",
    "step_rms_matrix",
    "string_figures",
    "team_figures",
    "threshold",
    "window_rms",
]
