"""Detectability, offline: the simplified neighbour model, the first-order example, the
residue's figures and the team-level bounds of Sec. III (Eqs. (1), (4)-(12), (17)-(19),
(24)-(27)).

What a vehicle runs in flight (the observer's chain, the rms window, the alarm, the re-link) is
in :mod:`formation_dfd.onboard`; this room analyses it before a mission. The public names are
re-exported here, imported on first use (python-control loads only when a name needs it); the
modules are ``model``, ``first_order``, ``detectability``, ``team``, ``residue``.
"""

from formation_dfd.lazy_exports import lazy_exports

_ORIGINS = {
    "hinf_norm": "formation_dfd.detection.detectability",
    "hinf_norm_first_order": "formation_dfd.detection.detectability",
    "lambda_h_first_order": "formation_dfd.detection.detectability",
    "min_detectable_fault": "formation_dfd.detection.detectability",
    "min_singular_value": "formation_dfd.detection.detectability",
    "sliding_rms": "formation_dfd.detection.detectability",
    "step_rms": "formation_dfd.detection.detectability",
    "step_rms_matrix": "formation_dfd.detection.detectability",
    "threshold": "formation_dfd.detection.detectability",
    "window_rms": "formation_dfd.detection.detectability",
    "FirstOrderFigures": "formation_dfd.detection.first_order",
    "FirstOrderParams": "formation_dfd.detection.first_order",
    "ParameterError": "formation_dfd.detection.first_order",
    "error_transfer": "formation_dfd.detection.first_order",
    "figures": "formation_dfd.detection.first_order",
    "simulate": "formation_dfd.detection.first_order",
    "SEC_IV_VEHICLES": "formation_dfd.detection.model",
    "AxisModel": "formation_dfd.detection.model",
    "ParameterBox": "formation_dfd.detection.model",
    "check_minimum_phase": "formation_dfd.detection.model",
    "TeamFigures": "formation_dfd.detection.team",
    "detectable_fault_bound": "formation_dfd.detection.team",
    "luenberger_design": "formation_dfd.detection.team",
    "paper_printed_design": "formation_dfd.detection.team",
    "string_figures": "formation_dfd.detection.team",
    "team_figures": "formation_dfd.detection.team",
}

__getattr__, __dir__ = lazy_exports(globals(), _ORIGINS)

__all__ = [
    "SEC_IV_VEHICLES",
    "AxisModel",
    "FirstOrderFigures",
    "FirstOrderParams",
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
