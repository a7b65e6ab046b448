"""Residue properties of one observer design, per axis (issue 6, item 6; docs/detectability.md
section 6).

For any `ObserverDesign` (printed, Luenberger, or the LMI synthesis of Prop. 1) this module
computes what decides whether its residue can be thresholded:

1. the DC gain from a constant position offset of the watched vehicle's reference to the
   residue, H_2(0), at the nominal model and at every vertex of the polytope of Eq. (1);
2. the cruise bias, the residue's steady value when the reference ramps at v m/s (notes
   item 11), from the ramp-response limit of H_2;
3. the fault transfer G(s) of Eq. (19), its step response over [0, tau], Lambda_G (Eq. (26)),
   sigma_min of the planar operator, ||G||_inf and the minimum detectable fault of Eq. (27);
4. the noise floor: the residue's stationary rms and the distribution of its windowed rms when
   the watcher's measurement of the neighbour's position carries sensor noise, through the
   measurement chain of Eqs. (13)-(15) (derivative filtered with tau_d), and the disturbance
   bound e_bar and analytic threshold J_th = 2 e_bar ||T_n||_inf that follow (Eq. (11) style).

Planar detection uses diag(axis, axis) (notes item 6): every figure here is per axis.
``python3 -m formation_dfd.detection.residue`` prints the table of docs/detectability.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import control
import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from formation_dfd.detection import detectability, team
from formation_dfd.detection.model import AxisModel, ParameterBox
from formation_dfd.errors import ModelError
from formation_dfd.onboard.observer import chain_matrices

if TYPE_CHECKING:
    from formation_dfd.scenarios.schema import Scenario

__all__ = [
    "MeasurementNoise",
    "NoiseFloor",
    "ResidueFigures",
    "corner_rms",
    "measurement_chain",
    "noise_floor",
    "report_tables",
    "residue_figures",
]

PAPER_THRESHOLD_VALUES: tuple[float, ...] = tuple(sorted(set(team.PAPER_THRESHOLDS.values())))
"""The distinct J_th of Sec. IV, m: 0.12, 0.125, 0.13."""


@dataclass(frozen=True)
class MeasurementNoise:
    """Noise on the watcher's measurement of its neighbour's position, per axis.

    The watcher k locates the watched vehicle i as its own position estimate plus the relative
    measurement: m = x_i + n_rel + e_own. Defaults are the scenario defaults (Table 1's reading
    in `sensors/suite.py`, the navigation filter of `navigation/filters.py`, 10 ms step).

    * n_rel: white Gaussian, drawn every `relative_period` and held (the relative sensor's
      sample and hold). Per axis sigma = hypot(sigma_range, spacing * sigma_bearing), the value
      the relative navigation channel uses: 0.0224 m at the 1 m spacing (range 0.02 m, bearing
      0.01 rad); the held samples have the PSD sigma^2 T sinc^2(f T), T the period
      (1.0e-5 m^2/Hz two-sided at low frequency). The raw held sample is used, not the relative
      filter's estimate: the observer does its own filtering, and a second filter's lag would
      enter the residue as mismatch.
    * e_own: the error of the watcher's own (x, y) estimate, the steady-state Kalman filter of
      its GPS channel (sigma `gps_sigma` every `gps_period`). Between corrections the error
      follows that filter's design model, white acceleration of PSD `own_position_q`; the
      correction is e <- (I - K C) e + K n_gps with the simulator's own gain K. This is the
      error the filter believes in: 0.21 m rms, where the 6-DOF simulator's is 0.16 m (the
      drag damps its velocity errors; scripts/residue_noise_check.py). The jumps at the fixes,
      which set the residue's floor, are the same in both.
    """

    relative_sigma: float = math.hypot(0.02, 0.01 * 1.0)  # m, per axis
    relative_period: float = 0.02  # s
    gps_sigma: float = 1.0  # m; 0 leaves the own-navigation error out
    gps_period: float = 1.0  # s
    own_position_q: float = 1e-6  # (m/s^2)^2/Hz, navigation.position_q
    dt: float = 0.01  # s, the detector's step (Sec. IV: 10 ms)
    tau_d: float = 0.05  # s, filtered derivative of Eq. (15)

    def __post_init__(self) -> None:
        for name in ("relative_sigma", "gps_sigma"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ModelError(f"noise.{name} must be a finite number >= 0 m (got {value!r})")
        for name in ("relative_period", "gps_period", "dt", "tau_d", "own_position_q"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ModelError(f"noise.{name} must be a finite number > 0 (got {value!r})")
        self.period_steps()

    def period_steps(self) -> tuple[int, int]:
        """(relative, gps) sensor periods in steps of dt; refuses periods that are not."""
        steps = []
        for name in ("relative_period", "gps_period"):
            ratio = getattr(self, name) / self.dt
            n = round(ratio)
            if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
                raise ModelError(
                    f"noise.{name} = {getattr(self, name)} s is not a whole multiple of "
                    f"dt = {self.dt} s; choose k * dt with k a positive integer"
                )
            steps.append(int(n))
        return steps[0], steps[1]

    @classmethod
    def from_scenario(cls, scenario: Scenario, tau_d: float = 0.05) -> MeasurementNoise:
        """The noise a vehicle of `scenario` sees: its sensors, navigation and step."""
        s = scenario.sensors
        relative = math.hypot(
            s.relative_range.sigma, scenario.guidance.spacing * s.relative_bearing.sigma
        )
        return cls(  # ideal sensors: the vehicles see true positions, no noise at all
            relative_sigma=0.0 if s.ideal else relative,
            relative_period=s.relative_range.period,
            gps_sigma=0.0 if s.ideal else s.gps.sigma,
            gps_period=s.gps.period,
            own_position_q=scenario.navigation.position_q,
            dt=scenario.dt,
            tau_d=tau_d,
        )


def measurement_chain(
    design: team.ObserverDesign, nominal: AxisModel | None = None, tau_d: float = 0.05
) -> control.StateSpace:
    """Measured position of the watched vehicle (m) -> residue (m), Eqs. (13)-(15), one axis.

    The watcher forms qbar = [m, s m/(tau_d s + 1)] (Eq. (15)), the input estimate
    zeta = F(s) (s qbar - A* qbar) with the design's input filter F (Eq. (14)), runs
    qh' = A_F qh + zeta + B_F m and outputs r = m - C_F qh (Eq. (13)). States: the derivative
    filter d (1), the input filter z (2 per order), qh (2). Driven by the true position it is
    the u -> r transfer H_2 up to the tau_d lag; driven by a position error it is the noise
    transfer T_n.

    Parameters
    ----------
    design : ObserverDesign
    nominal : AxisModel
        A*, the model the watcher inverts; default Sec. IV's.
    tau_d : float
        s, > 0.
    """
    a_star = (AxisModel() if nominal is None else nominal).a
    return control.ss(*chain_matrices(design, a_star, tau_d))


@dataclass(frozen=True)
class NoiseFloor:
    """The residue's response to the measurement noise, per axis (stationary, Gaussian).

    Sample-time figures of the detector running at `MeasurementNoise.dt`; the windowed rms is
    sqrt(mean of r^2 over the tau / dt samples of a window), the worst start of the window
    within the sensors' common period taken.
    """

    relative_sigma: float  # m, sigma of the held relative measurement
    own_navigation_rms: float  # m, stationary rms of the own position estimate's error
    measurement_rms: float  # m, stationary rms of n = n_rel + e_own
    residue_rms: float  # m, stationary rms of the residue
    window_mean_square_std: float  # m^2, std of the windowed mean square of the residue
    exceedance: float  # -, probability per window of the quantiles below
    window_rms_quantile: float  # m, windowed residue rms exceeded with that probability
    e_bar: float  # m, windowed rms of n exceeded with that probability (Eq. (11)'s e_bar)
    noise_hinf: float  # -, ||T_n||_inf, measured position -> residue
    analytic_threshold: float  # m, J_th = 2 e_bar ||T_n||_inf

    def to_dict(self) -> dict[str, float]:
        """Plain floats, JSON-ready."""
        return {k: float(v) for k, v in asdict(self).items()}


def _zoh(a: NDArray[np.float64], b: NDArray[np.float64], dt: float) -> tuple[NDArray, NDArray]:
    """Exact discretisation of x' = a x + b u with u held over dt."""
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = a, b
    e = scipy.linalg.expm(block * dt)
    return e[:n, :n], e[:n, n:]


def _noise_model(
    chain: control.StateSpace, noise: MeasurementNoise
) -> tuple[list[NDArray], list[NDArray], NDArray, NDArray]:
    """The periodic discrete system s_{k+1} = A_k s_k + G_k w_k, w_k standard normal.

    s = (chain states, held n_rel, own error (position, velocity)); the period is the common
    multiple of the two sensor periods. Returns (A_k), (G_k), the residue's row and the row of
    n = n_rel + e_own.
    """
    from formation_dfd.navigation.filters import steady_state_gain

    n_rel, n_gps = noise.period_steps()
    dt = noise.dt
    ad, bd = _zoh(chain.A, chain.B, dt)
    nc = ad.shape[0]
    own = noise.gps_sigma > 0.0
    n_state = nc + 1 + (2 if own else 0)
    pick_n = np.zeros(n_state)
    pick_n[nc] = 1.0
    if own:
        pick_n[nc + 1] = 1.0
    base = np.zeros((n_state, n_state))
    base[:nc, :nc] = ad
    base[:nc, :] += np.outer(bd[:, 0], pick_n)  # the chain reads the held m of this step
    q = noise.own_position_q
    phi = np.array([[1.0, dt], [0.0, 1.0]])
    q_chol = np.linalg.cholesky(q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]]))
    if own:
        gain = steady_state_gain(dt, n_gps, noise.gps_sigma, q).reshape(2, 1)
        correct = np.eye(2) - gain @ np.array([[1.0, 0.0]])
    period = math.lcm(n_rel, n_gps) if own else n_rel
    a_seq, g_seq = [], []
    for k in range(period):
        nxt = k + 1
        a_k = base.copy()
        g_k = np.zeros((n_state, 4))
        if nxt % n_rel:
            a_k[nc, nc] = 1.0  # held between relative samples
        else:
            g_k[nc, 0] = noise.relative_sigma
        if own:
            sl = slice(nc + 1, nc + 3)
            fix = correct if nxt % n_gps == 0 else np.eye(2)
            a_k[sl, sl] = fix @ phi
            g_k[sl, 1:3] = fix @ q_chol
            if nxt % n_gps == 0:
                g_k[sl, 3] = gain[:, 0] * noise.gps_sigma
        a_seq.append(a_k)
        g_seq.append(g_k)
    residue_row = np.zeros(n_state)
    residue_row[:nc] = chain.C[0]
    residue_row += float(chain.D[0, 0]) * pick_n
    return a_seq, g_seq, residue_row, pick_n


def _periodic_covariances(a_seq: Sequence[NDArray], g_seq: Sequence[NDArray]) -> NDArray:
    """Stationary covariances P_k of s_k at each phase k of the period, shape (N, n, n)."""
    n = a_seq[0].shape[0]
    mono, acc = np.eye(n), np.zeros((n, n))
    for a_k, g_k in zip(a_seq, g_seq, strict=True):
        mono = a_k @ mono
        acc = a_k @ acc @ a_k.T + g_k @ g_k.T
    p = [scipy.linalg.solve_discrete_lyapunov(mono, acc)]
    for a_k, g_k in zip(a_seq[:-1], g_seq[:-1], strict=True):
        p.append(a_k @ p[-1] @ a_k.T + g_k @ g_k.T)
    return np.array([0.5 * (x + x.T) for x in p])


def _window_covariances(
    a_seq: Sequence[NDArray], cov: NDArray, row: NDArray, n_window: int
) -> NDArray:
    """Covariance matrices of (r_p, ..., r_{p+n_w-1}) for every start phase p, (N, n_w, n_w).

    Cov(r_k, r_{k+m}) = row Phi(k+m, k) P_k row^T, Phi the product of the periodic A_k.
    """
    period = len(a_seq)
    a_arr = np.array(a_seq)
    vec = cov @ row  # (N, n): P_k row^T for every phase k
    lagged = np.empty((period, n_window))
    phases = np.arange(period)
    for m in range(n_window):
        lagged[:, m] = vec @ row
        vec = np.einsum("kij,kj->ki", a_arr[(phases + m) % period], vec)
    j = np.arange(n_window)
    lag = np.abs(j[:, None] - j[None, :])
    first = np.minimum(j[:, None], j[None, :])
    return np.array([lagged[(p + first) % period, lag] for p in range(period)])


def _tail_quantile(eigenvalues: NDArray, exceedance: float) -> float:
    """x with P(sum_i lam_i chi2_1 > x) = exceedance, by the Lugannani-Rice saddlepoint formula.

    The cumulant generating function of the sum is K(t) = -1/2 sum log(1 - 2 lam_i t); the
    saddlepoint t > 0 is searched directly, x = K'(t) being increasing in t.
    """
    from scipy.optimize import brentq

    if not eigenvalues.max() > 0.0:
        return 0.0  # no noise
    lam = eigenvalues[eigenvalues > 1e-12 * eigenvalues.max()]
    t_max = 0.5 / lam.max()

    def log_tail(t: float) -> float:
        one = 1.0 - 2.0 * lam * t
        x = float(np.sum(lam / one))
        w = math.sqrt(max(2.0 * (t * x + 0.5 * float(np.sum(np.log(one)))), 0.0))
        u = t * math.sqrt(float(np.sum(2.0 * lam**2 / one**2)))
        tail = 0.5
        if w > 0.1:
            density = math.exp(-0.5 * w * w) / math.sqrt(2.0 * math.pi)
            tail = 0.5 * math.erfc(w / math.sqrt(2.0)) + density * (1.0 / u - 1.0 / w)
        # Near the mean (w -> 0) the formula is 0/0; the tail there is about 1/2, far above
        # the probabilities asked for, so only the sign of the result matters.
        return math.log(tail if tail > 0.0 else 0.5) - math.log(exceedance)

    # The tail falls as t rises; bracket the root on a grid dense near 0 and near t_max.
    grid = t_max * np.concatenate(
        [2.0 ** -np.arange(30.0, 0.0, -2.0), 1.0 - 2.0 ** -np.arange(2.0, 45.0, 2.0)]
    )
    values = np.array([log_tail(t) for t in grid])
    k = int(np.argmax(values < 0.0))
    if values[k] >= 0.0 or k == 0:
        raise ModelError(f"exceedance {exceedance!r} is outside the range this tail formula covers")
    t_hat = brentq(log_tail, grid[k - 1], grid[k], xtol=1e-15 * t_max)
    return float(np.sum(lam / (1.0 - 2.0 * lam * t_hat)))


@dataclass(frozen=True)
class _WindowStatistics:
    mean_square: float  # stationary E r^2
    mean_square_std: float  # largest std of the windowed mean square over the start phases
    rms_quantile: float  # largest windowed rms exceeded with the probability asked


_EXACT_PHASES = 6  # start phases whose tail is computed exactly (the largest by the proxy)


def _window_statistics(
    a_seq: Sequence[NDArray], cov: NDArray, row: NDArray, n_window: int, exceedance: float
) -> _WindowStatistics:
    """Distribution of the windowed mean square (1/n_w) sum r_j^2 of a zero-mean Gaussian r.

    The sum is sum_i lam_i chi2_1, lam_i the eigenvalues of the window's covariance matrix
    S: its mean is tr S, its variance 2 ||S||_F^2, and its upper tail follows from the
    saddlepoint formula. The start phase matters (a 1 Hz GPS correction is a step in the
    measured position, and the residue passes steps): the phases are ranked by the
    moment-matched g chi2_h quantile (Satterthwaite; 7 % low against Monte Carlo when a slow
    and a fast noise mix) and the largest few computed exactly.
    """
    from scipy.stats import chi2

    windows = _window_covariances(a_seq, cov, row, n_window)
    mean = np.trace(windows, axis1=1, axis2=2)
    var = 2.0 * np.sum(windows**2, axis=(1, 2))
    with np.errstate(divide="ignore", invalid="ignore"):  # 0/0 without noise: any phase will do
        proxy = np.nan_to_num(var / (2.0 * mean) * chi2.isf(exceedance, 2.0 * mean**2 / var))
    worst = np.argsort(proxy)[-_EXACT_PHASES:]
    tails = [
        _tail_quantile(np.clip(np.linalg.eigvalsh(windows[k]), 0.0, None), exceedance)
        for k in worst
    ]
    return _WindowStatistics(
        mean_square=float(np.mean(np.einsum("i,kij,j->k", row, cov, row))),
        mean_square_std=float(np.sqrt(np.max(var))) / n_window,
        rms_quantile=math.sqrt(max(tails) / n_window),
    )


def noise_floor(
    design: team.ObserverDesign,
    nominal: AxisModel | None = None,
    noise: MeasurementNoise | None = None,
    tau: float = 1.0,
    exceedance: float = 1e-4,
) -> NoiseFloor:
    """The residue's noise floor, e_bar and the analytic threshold, per axis.

    The measured position m = x + n_rel + e_own (see `MeasurementNoise`) runs through
    `measurement_chain`, discretised exactly at dt with m held over each step (the detector's
    10 ms loop); the sensors make the system periodic over their common period, and the
    stationary covariances follow from the monodromy's discrete Lyapunov equation.

    Eq. (11)'s threshold J_th = 2 e_bar ||H||_inf here reads: e_bar the windowed rms of the
    position error n that is exceeded with probability `exceedance` per window (the
    disturbance bound, m), ||T_n||_inf the H-infinity norm of the continuous chain from the
    measured position to the residue (>= 1: the residue carries m directly), and the factor 2
    the paper's margin (docs/detectability.md, D4). In the paper's reading it bounds every
    disturbance of that rms, whatever its spectrum; `window_rms_quantile` is the same
    probability's value for the actual residue, the smallest threshold this noise alone
    crosses that rarely.

    Parameters
    ----------
    design : ObserverDesign
    nominal : AxisModel
        A*; default Sec. IV's.
    noise : MeasurementNoise
        Default: the scenario defaults.
    tau : float
        s, rms window (Sec. IV: 1 s), a whole number of steps dt.
    exceedance : float
        Probability per window, in (0, 0.1].
    """
    nz = MeasurementNoise() if noise is None else noise
    if not 0.0 < exceedance <= 0.1:
        raise ModelError(f"exceedance must lie in (0, 0.1] (got {exceedance!r})")
    n_window = round(tau / nz.dt)
    if n_window < 1 or abs(tau / nz.dt - n_window) > 1e-9 * n_window:
        raise ModelError(f"tau = {tau} s must be a whole multiple of noise.dt = {nz.dt} s")
    chain = measurement_chain(design, nominal, nz.tau_d)
    a_seq, g_seq, residue_row, n_row = _noise_model(chain, nz)
    cov = _periodic_covariances(a_seq, g_seq)
    res = _window_statistics(a_seq, cov, residue_row, n_window, exceedance)
    meas = _window_statistics(a_seq, cov, n_row, n_window, exceedance)
    own = np.mean(cov[:, -2, -2]) if nz.gps_sigma > 0.0 else 0.0
    hinf = detectability.hinf_norm(chain)
    return NoiseFloor(
        relative_sigma=nz.relative_sigma,
        own_navigation_rms=float(np.sqrt(own)),
        measurement_rms=math.sqrt(meas.mean_square),
        residue_rms=math.sqrt(res.mean_square),
        window_mean_square_std=res.mean_square_std,
        exceedance=exceedance,
        window_rms_quantile=res.rms_quantile,
        e_bar=meas.rms_quantile,
        noise_hinf=hinf,
        analytic_threshold=detectability.threshold(meas.rms_quantile, hinf),
    )


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True)
class ResidueFigures:
    """The residue properties of one design, per axis (docs/detectability.md, section 6)."""

    design: str
    input_filter: str
    tau_f: float  # s
    tau: float  # s, rms window
    reference_dc_gain: float  # -, H_2(0) at the nominal model; 0 for a usable design
    reference_dc_gain_max: float  # -, max over the polytope's vertices of |H_2,j(0)|
    cruise_speed: float  # m/s
    cruise_bias: float  # m, steady residue at cruise_speed, nominal (inf if H_2(0) != 0)
    cruise_bias_max: float  # m, max over the vertices of |cruise bias|
    corner_rms: float  # m, largest windowed rms when a cruise starts or stops (see corner_rms)
    step_time: NDArray[np.float64]  # s, (n,) over [0, tau]
    step_response: NDArray[np.float64]  # m per m/s^2, unit-step response of G
    lambda_g: float  # s^2, Lambda_G(tau) per axis (Eq. (26))
    sigma_min_planar: float  # s^2, sigma_min of the planar diag(Lambda_G, Lambda_G)
    g_hinf: float  # s^2, ||G||_inf
    thresholds: tuple[float, ...]  # m, J_th given
    fault_bounds: tuple[float, ...]  # m/s^2, Eq. (27) for each threshold
    noise: NoiseFloor
    noise_fault_bound: float  # m/s^2, Eq. (27) with the analytic threshold of the noise

    @property
    def required_threshold(self) -> float:
        """m: corner_rms + the noise's windowed-rms quantile, a threshold the fault-free
        residue exceeds in cruise and at corners in at most `noise.exceedance` of the windows
        (triangle inequality for the windowed rms); inf for a design with a DC gain."""
        return self.corner_rms + self.noise.window_rms_quantile

    @property
    def required_fault_bound(self) -> float:
        """m/s^2, Eq. (27) with `required_threshold`."""
        return team.detectable_fault_bound(self.required_threshold, self.sigma_min_planar)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: plain floats and lists; an infinite cruise bias is None."""
        return {
            "design": self.design,
            "input_filter": self.input_filter,
            "tau_f": self.tau_f,
            "tau": self.tau,
            "reference_dc_gain": self.reference_dc_gain,
            "reference_dc_gain_max": self.reference_dc_gain_max,
            "cruise_speed": self.cruise_speed,
            "cruise_bias": _finite_or_none(self.cruise_bias),
            "cruise_bias_max": _finite_or_none(self.cruise_bias_max),
            "corner_rms": _finite_or_none(self.corner_rms),
            "required_threshold": _finite_or_none(self.required_threshold),
            "required_fault_bound": _finite_or_none(self.required_fault_bound),
            "step_response": {
                "t": [float(x) for x in self.step_time],
                "residue": [float(x) for x in self.step_response],
            },
            "lambda_g": self.lambda_g,
            "sigma_min_planar": self.sigma_min_planar,
            "g_hinf": self.g_hinf,
            "min_detectable_fault": [
                {"threshold": j, "fault": d}
                for j, d in zip(self.thresholds, self.fault_bounds, strict=True)
            ],
            "noise": self.noise.to_dict(),
            "noise_fault_bound": self.noise_fault_bound,
        }


def corner_rms(
    systems: Iterable[control.StateSpace], speed: float = 1.0, tau: float = 1.0
) -> float:
    """Largest windowed rms of the residue when the reference starts or stops a ramp, m.

    On the square, at a corner the reference stops ramping on one axis and starts on the other
    (notes item 11). For a reference u -> residue system H with H(0) = 0, let y be the residue
    of a ramp of slope `speed` started at rest (y -> b, the cruise bias). Starting a cruise
    gives y; stopping one gives b - y (superposition of the ramp and its delayed negative),
    after a cruise at b. Both are simulated (`control.forced_response`, 10 ms, until 150 s)
    and their largest rms over windows of `tau` taken, over all `systems`; inf if H(0) != 0.
    The ramp is generated by two extra states, so the response is exact at the samples.
    For the printed first-order filter the largest is the cruise bias itself; a type-2 filter
    has no bias but a transient at the corner.
    """
    dt, horizon = 0.01, 150.0
    t = np.arange(round(horizon / dt) + 1) * dt
    lead = round(tau / dt)
    worst = 0.0
    for sys in systems:
        bias = team.ramp_bias(sys, speed)
        if not math.isfinite(bias):
            return float("inf")
        y = _ramp_response(sys, speed, dt, t.size)
        stop = np.concatenate([np.full(lead, bias), bias - y])
        t_stop = np.arange(stop.size) * dt
        worst = max(
            worst,
            float(np.max(detectability.sliding_rms(t, y, tau))),
            float(np.max(detectability.sliding_rms(t_stop, stop, tau)[lead:])),
        )
    return worst


def _ramp_response(
    sys: control.StateSpace, speed: float, dt: float, n_samples: int
) -> NDArray[np.float64]:
    """Output of a single-input system at rest for u = speed * t, at t = k dt, exactly."""
    n = sys.nstates
    aug = np.zeros((n + 2, n + 2))  # states (x, u, u')
    aug[:n, :n], aug[:n, n] = sys.A, sys.B[:, 0]
    aug[n, n + 1] = 1.0
    step = scipy.linalg.expm(aug * dt)
    out_row = np.concatenate([sys.C[0], [float(sys.D[0, 0])], [0.0]])
    state = np.zeros(n + 2)
    state[n + 1] = speed
    # y[k B + j] = out_row step^j (step^B)^k state: two short loops instead of one long one.
    block = math.isqrt(n_samples) + 1
    rows = [out_row]
    for _ in range(block - 1):
        rows.append(rows[-1] @ step)
    jump = np.linalg.matrix_power(step, block)
    starts = [state]
    for _ in range(-(-n_samples // block) - 1):
        starts.append(jump @ starts[-1])
    return (np.array(starts) @ np.array(rows).T).reshape(-1)[:n_samples]


def residue_figures(
    design: team.ObserverDesign,
    *,
    nominal: AxisModel | None = None,
    box: ParameterBox | None = None,
    tau: float = 1.0,
    thresholds: Iterable[float] | Mapping[int, float] = PAPER_THRESHOLD_VALUES,
    noise: MeasurementNoise | None = None,
    cruise_speed: float = 1.0,
    exceedance: float = 1e-4,
    step_samples: int = 201,
) -> ResidueFigures:
    """All residue figures of one design (per axis; planar = diag(axis, axis)).

    Parameters
    ----------
    design : ObserverDesign
    nominal : AxisModel
        A*, the model the watcher inverts; default the box's centre.
    box : ParameterBox
        The polytope of Eq. (1) whose vertices bound the DC gain and the cruise bias; default
        Sec. IV's.
    tau : float
        s, rms window and step-response horizon.
    thresholds : iterable of float, or mapping of vehicle to float
        m, the J_th for Eq. (27); default the paper's 0.12, 0.125, 0.13. A mapping (such as
        `team.PAPER_THRESHOLDS`) gives its distinct values.
    noise : MeasurementNoise
        See `noise_floor`.
    cruise_speed : float
        m/s, slope of the reference ramp.
    exceedance : float
        Probability per window of the noise quantiles.
    step_samples : int
        Points of the step response over [0, tau].
    """
    b = ParameterBox() if box is None else box
    model = b.nominal if nominal is None else nominal
    h2 = team.input_transfer(design, model, model)
    vertex_h2 = [team.residue_system(design, model.a, a_j, b_j) for a_j, b_j in b.vertex_matrices()]
    g = team.fault_transfer(design, model)
    t = np.linspace(0.0, tau, step_samples)
    step = np.asarray(control.step_response(g, t).y).reshape(-1)
    sigma = detectability.min_singular_value(detectability.step_rms_matrix(team.planar(g), tau))
    if isinstance(thresholds, Mapping):  # e.g. PAPER_THRESHOLDS, keyed by the watcher
        thresholds = sorted(set(thresholds.values()))
    j_th = tuple(float(j) for j in thresholds)
    floor = noise_floor(design, model, noise, tau, exceedance)
    return ResidueFigures(
        design=design.name,
        input_filter=design.input_filter,
        tau_f=design.tau_f,
        tau=tau,
        reference_dc_gain=_dc_gain(h2),
        reference_dc_gain_max=max(abs(_dc_gain(h)) for h in vertex_h2),
        cruise_speed=cruise_speed,
        cruise_bias=team.ramp_bias(h2, cruise_speed),
        cruise_bias_max=max(abs(team.ramp_bias(h, cruise_speed)) for h in vertex_h2),
        corner_rms=corner_rms([h2, *vertex_h2], cruise_speed, tau),
        step_time=t,
        step_response=step,
        lambda_g=detectability.step_rms(g, tau),
        sigma_min_planar=sigma,
        g_hinf=detectability.hinf_norm(g),
        thresholds=j_th,
        fault_bounds=tuple(team.detectable_fault_bound(j, sigma) for j in j_th),
        noise=floor,
        noise_fault_bound=team.detectable_fault_bound(floor.analytic_threshold, sigma),
    )


def _dc_gain(system: control.StateSpace) -> float:
    return float(np.squeeze(system.C @ np.linalg.solve(-system.A, system.B) + system.D))


def _shipped_designs() -> list[team.ObserverDesign]:
    """The printed matrices of Sec. IV and two Luenberger designs, each with both filters."""
    import dataclasses

    out = []
    for base in (
        team.paper_printed_design(),
        team.luenberger_design((3.0, 2.0)),
        team.luenberger_design((10.0, 20.0)),
    ):
        out.append(base)
        out.append(
            dataclasses.replace(base, name=f"{base.name}, type-2", input_filter="type-2")
            if base.name.startswith("paper")
            else team.luenberger_design(
                (float(base.b_f[0, 0]), float(base.b_f[1, 0])), input_filter="type-2"
            )
        )
    return out


def _cell(value: float, fmt: str = ".3g") -> str:
    """A table cell: rounding residue below 1e-12 printed as 0, an infinite value as ∞."""
    if not math.isfinite(value):
        return "∞"
    return "0" if abs(value) < 1e-12 else format(value, fmt)


def report_tables(designs: Sequence[team.ObserverDesign] | None = None) -> str:
    """The two Markdown tables of docs/detectability.md section 6 (Sec. IV defaults)."""
    rows = _shipped_designs() if designs is None else list(designs)
    quiet = MeasurementNoise(gps_sigma=0.0)
    head_a = (
        "| design | H₂(0) nominal / max | cruise bias at 1 m/s, nominal / max (m) "
        "| corner (m) | Λ_G = σ_min (s²) | ‖G‖∞ (s²) "
        "| D for J_th = 0.12 / 0.125 / 0.13 (m/s²) |\n"
        "| --- | --- | --- | --- | --- | --- | --- |"
    )
    head_b = (
        "| design | residue rms (m) | windowed rms, P = 1e-4 (m) | same, relative sensor only "
        "| ē (m) | ‖T_n‖∞ | J_th = 2ē‖T_n‖∞ (m) | corner + noise (m) | D for it (m/s²) |\n"
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    lines_a, lines_b = [head_a], [head_b]
    for design in rows:
        f = residue_figures(design)
        n = f.noise
        alone = noise_floor(design, noise=quiet)
        lines_a.append(
            f"| {f.design} | {_cell(f.reference_dc_gain)} / {_cell(f.reference_dc_gain_max)} "
            f"| {_cell(abs(f.cruise_bias))} / {_cell(f.cruise_bias_max)} "
            f"| {_cell(f.corner_rms)} | {f.sigma_min_planar:.4f} | {f.g_hinf:.3g} "
            f"| {' / '.join(format(d, '.3g') for d in f.fault_bounds)} |"
        )
        lines_b.append(
            f"| {f.design} | {n.residue_rms:.3g} | {n.window_rms_quantile:.3g} "
            f"| {alone.window_rms_quantile:.3g} | {n.e_bar:.3g} | {n.noise_hinf:.3g} "
            f"| {n.analytic_threshold:.3g} | {_cell(f.required_threshold)} "
            f"| {_cell(f.required_fault_bound)} |"
        )
    return "\n".join(lines_a) + "\n\n" + "\n".join(lines_b)


if __name__ == "__main__":
    print(report_tables())
