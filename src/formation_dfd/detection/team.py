"""Team-level detectability figures, Sec. III.B-C, Eqs. (13)-(19) and (25)-(27), per axis.

Vehicle k watches its neighbour i through one axis of the simplified model (Sec. IV, notes
item 6)::

    q' = A(alpha) q + B(alpha) u + E delta,     y = C q = x,

u the guidance input of i (its predecessor's position less the offset), delta the fault. The
watcher does not know u: it inverts the nominal model and low-passes the result (Eq. (14),
ideal derivatives, tau_d -> 0), and runs the observer of Eq. (13)::

    zeta  = F(s) (q' - A* q),  F = 1/(tau_f s + 1)     (filtered input estimate)
    qh'   = A_F qh + zeta + B_F C q,                   r = C q - C_F qh.

F is the printed first-order filter ("type-1") or, as an option of the design, the type-2
filter (2 tau_f s + 1)/(tau_f s + 1)^2 that tracks ramps (`InputFilter`).

Writing q' = A* q + w with w = A~ q + B u + E delta, the residue is r = H_1(s) w, where H_1 is
the system above driven by w. Hence (Eq. (19), general observer; decision T1 of
docs/detectability.md):

    G(s)   = H_1(s) E           fault -> residue
    H_1 A~ = H_1(s) A~(alpha)   model mismatch acting on the neighbour's state
    H_2(s)                      input u -> residue, exactly, for the true alpha

For a Luenberger-structured observer (A_F = A* - L C, B_F = L, C_F = C),
H_1(s) = C (sI - A_F)^-1 tau_f s / (tau_f s + 1): the low-pass-filtered derivative of Eq. (19).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import control
import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.detection import detectability
from formation_dfd.detection.model import AXIS_OUTPUT, SEC_IV_VEHICLES, AxisModel, ParameterBox
from formation_dfd.onboard.observer import InputFilter, ObserverDesign, input_filter_realization
from formation_dfd.onboard.thresholds import PAPER_THRESHOLDS

__all__ = [
    "ACCELERATION_FAULT",
    "PAPER_THRESHOLDS",
    "InputFilter",
    "ObserverDesign",
    "StringFigures",
    "StringScenario",
    "TeamFigures",
    "detectable_fault_bound",
    "fault_transfer",
    "input_filter_realization",
    "input_transfer",
    "luenberger_design",
    "mismatch_transfers",
    "paper_printed_design",
    "planar",
    "ramp_bias",
    "residue_system",
    "string_figures",
    "team_figures",
    "threshold_bound",
]

ACCELERATION_FAULT: NDArray[np.float64] = np.array([[0.0], [1.0]])
"""E: the fault enters as an acceleration, m/s^2 (a hardover is a force), shape (2, 1)."""


def paper_printed_design(tau_f: float = 5.0, c_f_sign: float = 1.0) -> ObserverDesign:
    """The matrices printed in Sec. IV, read literally (r = x - c_F qh with c_f_sign = 1).

    a_F = [[-2.56, 0.95], [-0.14, -0.84]], b_F = 1e-2 [-3.85, -0.76]^T, c_F = [-89.85, 9.64].
    c_f_sign = -1 gives the other sign reading, r = x + c_F qh (notes, item 3).
    """
    return ObserverDesign(
        name="paper printed" + ("" if c_f_sign == 1.0 else " (r = x + c_F qh)"),
        a_f=[[-2.56, 0.95], [-0.14, -0.84]],
        b_f=[[-3.85e-2], [-0.76e-2]],
        c_f=c_f_sign * np.array([[-89.85, 9.64]]),
        tau_f=tau_f,
    )


def luenberger_design(
    gain: Sequence[float] = (3.0, 2.0),
    nominal: AxisModel | None = None,
    tau_f: float = 5.0,
    input_filter: InputFilter = "type-1",
) -> ObserverDesign:
    """A Luenberger-structured observer: A_F = A* - L C, B_F = L, C_F = C.

    Parameters
    ----------
    gain : sequence of 2 floats
        L = (l1 [1/s], l2 [1/s^2]); default (3, 2), one of the gains of notes item 11.
    nominal : AxisModel
        The model at alpha*; default Sec. IV's (0.35 rad/s, 0.85).
    tau_f : float
        s.
    input_filter : {"type-1", "type-2"}
        The filter of Eq. (14); see `InputFilter`.
    """
    model = AxisModel() if nominal is None else nominal
    ell = np.asarray(gain, dtype=float).reshape(2, 1)
    return ObserverDesign(
        name=f"Luenberger L = ({ell[0, 0]:g}, {ell[1, 0]:g})"
        + ("" if input_filter == "type-1" else f", {input_filter}"),
        a_f=model.a - ell @ AXIS_OUTPUT,
        b_f=ell,
        c_f=AXIS_OUTPUT,
        tau_f=tau_f,
        input_filter=input_filter,
    )


def residue_system(
    design: ObserverDesign,
    nominal_a: ArrayLike,
    true_a: ArrayLike,
    input_matrix: ArrayLike,
) -> control.StateSpace:
    """Neighbour, filtered input estimate and observer, from an input to the residue.

    States (q, z, qh): q (2) the neighbour, z (2 per order of the input filter) the filter of
    Eq. (14) applied to w = q' - nominal_a q, whose output is the input estimate zeta, and qh
    (2) the observer; q' = true_a q + input_matrix v. The watcher inverts the model nominal_a
    (Eq. (14) with ideal derivatives) with the design's input filter.

    Parameters
    ----------
    design : ObserverDesign
    nominal_a : array_like, shape (2, 2)
        A*, the model the watcher inverts.
    true_a : array_like, shape (2, 2)
        A(alpha) of the watched vehicle.
    input_matrix : array_like, shape (2, m)
        How the input v enters q'.

    Returns
    -------
    control.StateSpace
        m inputs, 1 output (the residue r, m).
    """
    a_star, a_true = np.asarray(nominal_a, float), np.asarray(true_a, float)
    b_in = np.asarray(input_matrix, float).reshape(2, -1)
    a_z, b_z, c_z = (
        np.kron(m, np.eye(2)) for m in input_filter_realization(design.input_filter, design.tau_f)
    )
    nz = a_z.shape[0]
    state = np.block(
        [
            [a_true, np.zeros((2, nz)), np.zeros((2, 2))],
            [b_z @ (a_true - a_star), a_z, np.zeros((nz, 2))],
            [design.b_f @ AXIS_OUTPUT, c_z, design.a_f],
        ]
    )
    inputs = np.vstack([b_in, b_z @ b_in, np.zeros_like(b_in)])
    output = np.hstack([AXIS_OUTPUT, np.zeros((1, nz)), -design.c_f])
    return control.ss(state, inputs, output, np.zeros((1, b_in.shape[1])))


def fault_transfer(
    design: ObserverDesign,
    nominal: AxisModel | None = None,
    fault_direction: ArrayLike = ACCELERATION_FAULT,
) -> control.StateSpace:
    """G(s) of Eq. (19): fault delta -> residue on the nominal model, (1 x 1) per axis."""
    model = AxisModel() if nominal is None else nominal
    return residue_system(design, model.a, model.a, fault_direction)


def input_transfer(
    design: ObserverDesign, true_model: AxisModel | None = None, nominal: AxisModel | None = None
) -> control.StateSpace:
    """H_2: guidance input u (m) -> residue (m), exact for the watched vehicle's alpha."""
    model = AxisModel() if nominal is None else nominal
    true = model if true_model is None else true_model
    return residue_system(design, model.a, true.a, true.b)


def mismatch_transfers(
    design: ObserverDesign, box: ParameterBox | None = None
) -> list[control.StateSpace]:
    """H_1(s) A~_j at each vertex j of the polytope: neighbour state q -> residue, (1 x 2)."""
    b = ParameterBox() if box is None else box
    a_star = b.nominal.a
    return [residue_system(design, a_star, a_star, a_j - a_star) for a_j, _ in b.vertex_matrices()]


def planar(axis: control.StateSpace) -> control.StateSpace:
    """The planar (x, y) system diag(axis, axis) of notes item 6."""
    return control.append(axis, axis)


def ramp_bias(system: control.StateSpace, slope: float = 1.0) -> float:
    """Steady residue for a ramp input of the given slope (e.g. cruise at v m/s).

    For u = v t, y(t) -> v H(0) t + v H'(0); with H(0) = 0 the limit is v H'(0) =
    -v C A^-2 B. Returns inf when H(0) != 0 (the residue then grows with the position).
    """
    sys = control.ss(system)
    dc = float(np.squeeze(sys.C @ np.linalg.solve(-sys.A, sys.B) + sys.D))
    if abs(dc) > 1e-9:
        return float("inf")
    slope_gain = -sys.C @ np.linalg.solve(sys.A, np.linalg.solve(sys.A, sys.B))
    return float(slope * np.squeeze(slope_gain))


def detectable_fault_bound(j_th: float, sigma_min: float) -> float:
    """Eq. (27): ``|D_i| >= J_th,i / sigma_min(Lambda_G(tau - t_f))``, unit of delta."""
    return j_th / sigma_min


def threshold_bound(state_bound: float, mismatch_gain: float, input_rms: float) -> float:
    """The J_th,i of Eq. (27): [a_i1 + phi_i1(rho_0i)] ||H_1 A~||_inf + ||H_2||_tau, m.

    Parameters
    ----------
    state_bound : float
        a_i1 + phi_i1(rho_0i), the bound on the windowed rms of the neighbour's state.
    mismatch_gain : float
        ||H_1 A~||_inf over the polytope.
    input_rms : float
        ||H_2||_tau, the windowed rms of the input's contribution to the residue, m.
    """
    return state_bound * mismatch_gain + input_rms


@dataclass(frozen=True)
class TeamFigures:
    """Detectability figures of one observer design, per axis (Sec. III.C)."""

    design: str
    tau: float  # s, rms window
    lambda_g: float  # s^2 (m per m/s^2), Lambda_G(tau - t_f) per axis
    sigma_min_planar: float  # s^2, sigma_min of the planar 2 x 2 operator
    g_hinf: float  # s^2, ||G||_inf
    mismatch_hinf: float  # -, max over vertices of ||H_1 A~_j||_inf
    input_hinf: float  # -, ||H_2||_inf at alpha*
    reference_dc_gain: float  # -, H_2(0): residue per metre of constant reference
    cruise_bias: float  # m, steady residue at 1 m/s cruise (inf if H_2(0) != 0)

    def fault_bound(self, j_th: float) -> float:
        """Eq. (27) for this design: the smallest guaranteed-detectable fault, m/s^2."""
        return detectable_fault_bound(j_th, self.sigma_min_planar)


def team_figures(
    design: ObserverDesign, box: ParameterBox | None = None, tau: float = 1.0
) -> TeamFigures:
    """G, Lambda_G, sigma_min, ||H_1 A~||_inf, H_2 and its cruise bias for one design."""
    b = ParameterBox() if box is None else box
    g = fault_transfer(design, b.nominal)
    h2 = input_transfer(design, b.nominal, b.nominal)
    lam_planar = detectability.step_rms_matrix(planar(g), tau)
    return TeamFigures(
        design=design.name,
        tau=tau,
        lambda_g=detectability.step_rms(g, tau),
        sigma_min_planar=detectability.min_singular_value(lam_planar),
        g_hinf=detectability.hinf_norm(g),
        mismatch_hinf=max(detectability.hinf_norm(h) for h in mismatch_transfers(design, b)),
        input_hinf=detectability.hinf_norm(h2),
        reference_dc_gain=float(np.squeeze(control.dcgain(h2))),
        cruise_bias=ramp_bias(h2, 1.0),
    )


@dataclass(frozen=True)
class StringScenario:
    """A linear string of simplified models along one axis (Sec. IV numbering 1..9).

    The leader's reference moves at `speed` from t = 0 and stops at `t_corner` (on this axis,
    the square's corner); each follower's input is its predecessor's position (deviation
    coordinates: every vehicle starts at rest at its formation slot, offsets removed).
    """

    speed: float = 1.0  # m/s, leader's reference speed on the leg
    t_corner: float = 100.0  # s, when the reference stops on this axis
    duration: float = 200.0  # s
    dt: float = 0.1  # s, sample period (the rms window holds 10 samples)
    tau: float = 1.0  # s, rms window
    vehicles: Mapping[int, tuple[float, float]] = field(default_factory=lambda: SEC_IV_VEHICLES)
    rho: float = 1.0  # m, spacing rho* along the string


@dataclass(frozen=True)
class StringFigures:
    """Fault-free residues along the string and the resulting Eq. (27) bounds."""

    design: str
    watched: tuple[int, ...]  # watched vehicle i (the watcher is i + 1)
    distance: NDArray[np.float64]  # m, rho_0i = (i - 1) rho*
    tracking_rms: NDArray[np.float64]  # m, sup windowed rms of x_i - (leader's x), fault free
    required_threshold: NDArray[np.float64]  # m, sup windowed rms of the fault-free residue
    fault_bound: NDArray[np.float64]  # m/s^2, required_threshold / sigma_min (Eq. (27))
    bound_threshold: NDArray[np.float64]  # m, Eq. (27)'s J_th,i with tracking_rms as a_i1+phi
    bound_fault: NDArray[np.float64]  # m/s^2, bound_threshold / sigma_min
    paper_fault_bound: NDArray[np.float64]  # m/s^2, PAPER_THRESHOLDS[i + 1] / sigma_min
    sigma_min: float  # s^2


def string_figures(
    design: ObserverDesign,
    scenario: StringScenario | None = None,
    watched: Iterable[int] = range(2, 9),
    nominal: AxisModel | None = None,
) -> StringFigures:
    """Growth of the required threshold and of the D_i bound with the distance to the leader.

    Each watched vehicle i runs its own Sec. IV model; the watcher i + 1 runs `design` on the
    nominal model. Two thresholds are computed per vehicle:

    * required: the fault-free residue's largest windowed rms, the smallest threshold that
      raises no false alarm in this manoeuvre (exact for the linear string);
    * bound: Eq. (27)'s J_th,i, with a_i1 + phi_i1(rho_0i) taken as the largest windowed rms of
      the vehicle's lag behind the leader and ||H_2||_tau as the largest windowed rms of the
      nominal input-to-residue response.

    Dividing each by sigma_min(Lambda_G) gives the D_i bound of Eq. (27), m/s^2.
    """
    sc = StringScenario() if scenario is None else scenario
    model = AxisModel() if nominal is None else nominal
    ids = tuple(watched)
    t = np.arange(round(sc.duration / sc.dt) + 1) * sc.dt
    reference = sc.speed * np.minimum(t, sc.t_corner)
    positions = {0: reference}
    for i in range(1, max(ids) + 1):
        axis = AxisModel(*sc.vehicles[i])
        positions[i] = np.asarray(control.forced_response(axis.system(), t, positions[i - 1]).y[0])
    figs = team_figures(design, ParameterBox(model.omega, model.xi), sc.tau)
    sigma = figs.sigma_min_planar
    h2_nominal = input_transfer(design, model, model)
    tracking, required, bound = [], [], []
    for i in ids:
        u = positions[i - 1]
        h2 = input_transfer(design, AxisModel(*sc.vehicles[i]), model)
        residue = np.asarray(control.forced_response(h2, t, u).y[0])
        required.append(float(np.max(detectability.sliding_rms(t, residue, sc.tau))))
        lag = positions[i] - positions[1]
        tracking.append(float(np.max(detectability.sliding_rms(t, lag, sc.tau))))
        nominal_residue = np.asarray(control.forced_response(h2_nominal, t, u).y[0])
        input_rms = float(np.max(detectability.sliding_rms(t, nominal_residue, sc.tau)))
        bound.append(threshold_bound(tracking[-1], figs.mismatch_hinf, input_rms))
    req, bnd = np.array(required), np.array(bound)
    return StringFigures(
        design=design.name,
        watched=ids,
        distance=sc.rho * (np.array(ids, dtype=float) - 1.0),
        tracking_rms=np.array(tracking),
        required_threshold=req,
        fault_bound=req / sigma,
        bound_threshold=bnd,
        bound_fault=bnd / sigma,
        paper_fault_bound=np.array([PAPER_THRESHOLDS.get(i + 1, np.nan) for i in ids]) / sigma,
        sigma_min=sigma,
    )
