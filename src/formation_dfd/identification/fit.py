"""The fit of Eq. (1) to one vehicle's flight: ω, ξ by nonlinear least squares.

The model is simulated exactly for an input that is linear between samples (first-order hold,
the discretisation :func:`scipy.signal.lsim` uses), from the measured initial position and
velocity, and (ω, ξ) are fitted by :func:`scipy.optimize.least_squares` over both planar axes
jointly, started from the best point of a coarse logarithmic grid so that the local solver does
not stop in a side valley (docs/identification.md).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import linalg, optimize, signal

from formation_dfd.identification.polytope import POLYTOPE_NOMINAL

if TYPE_CHECKING:
    from numpy.typing import ArrayLike


# Coarse start grid of the local solver: ω in rad/s, ξ dimensionless.
_GRID_OMEGA = np.geomspace(0.03, 5.0, 14)
_GRID_XI = np.geomspace(0.05, 6.0, 14)
_OMEGA_MIN = 1e-3  # rad/s
_OMEGA_MAX_NYQUIST = 0.5  # ω is capped at this fraction of the Nyquist frequency π/dt
_XI_BOUNDS = (1e-3, 50.0)
_UNIFORM_RTOL = 1e-6  # relative tolerance on the sample spacing


@dataclass(frozen=True)
class FitResult:
    """Fitted (ω, ξ) of one vehicle and the quality of the fit.

    Attributes
    ----------
    omega : float
        Natural frequency ω, rad/s.
    xi : float
        Damping ratio ξ.
    rmse : float
        Root-mean-square output error over all samples and axes, m.
    max_error : float
        Largest absolute output error, m.
    r2 : float
        Coefficient of determination of the positions, 1 − SSE/Σ(y − ȳ)² (per-axis means).
        On a 100 m square this is close to 1 for any sensible model; see ``r2_tracking``.
    r2_tracking : float
        Fraction of the tracking error explained: 1 − SSE/Σ(y − u)². The naive model "the
        vehicle is where its law puts it" (x = u) scores 0; a perfect model scores 1.
    velocity0 : tuple of float
        Initial velocity per axis used by the simulation, m/s (measured, or fitted).
    n_samples : int
        Samples per axis.
    n_axes : int
        Number of axes fitted jointly.
    t_start, t_end : float
        The time window of the data, s.
    vehicle : int or None
        Vehicle id (1..n) when the fit comes from a simulation, else None.
    success : bool
        Whether the least-squares solver reported convergence.
    message : str
        The solver's message.
    at_bound : bool
        The solution lies on a bound of the search (ω ≤ π/(2 dt), 10⁻³ ≤ ξ ≤ 50): the data do
        not determine (ω, ξ), typically because the vehicle tracks its input with no visible
        dynamics (see ``ramp_lag``, which stays well determined).
    n_runs : int
        Number of runs averaged (:func:`identify_scenario` with several seeds), else 1.
    omega_spread, xi_spread : float
        Sample standard deviation of ω (rad/s) and ξ over those runs; 0 for a single run.
    r2_target : float
        1 − SSE/Σ(y − target)², the fraction of the recorded spacing error (position minus
        ``traces.target``) explained, set by :func:`identify_fleet` (NaN for a bare
        :func:`fit_second_order`). Equal to ``r2_tracking`` when the input is the target; with
        the plan-equivalent input (decision I4) it is the figure comparable across inputs,
        since that input sits a cruise lag ahead of the target.
    model_input : str
        The input of the fit (:data:`MODEL_INPUTS`): ``"target"`` or ``"plan-equivalent"``.
    """

    omega: float
    xi: float
    rmse: float
    max_error: float
    r2: float
    r2_tracking: float
    velocity0: tuple[float, ...]
    n_samples: int
    n_axes: int
    t_start: float
    t_end: float
    vehicle: int | None = None
    success: bool = True
    message: str = ""
    at_bound: bool = False
    n_runs: int = 1
    omega_spread: float = 0.0
    xi_spread: float = 0.0
    r2_target: float = math.nan
    model_input: str = "target"

    @property
    def ramp_lag(self) -> float:
        """Steady lag behind a ramp input per unit speed, s: 2ξ/ω (m of lag per m/s)."""
        return 2.0 * self.xi / self.omega

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (adds ``ramp_lag_s``)."""
        d = asdict(self)
        d["velocity0"] = list(self.velocity0)
        d["ramp_lag_s"] = self.ramp_lag
        if math.isnan(self.r2_target):  # JSON has no NaN
            d["r2_target"] = None
        return d


# ---------------------------------------------------------------------------- the model
def _foh_matrices(omega: float, xi: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact discretisation of (A_d, B_d) for an input linear between samples.

    Returns Φ (2, 2), Γ0 (2,), Γ1 (2,) with q_{k+1} = Φ q_k + Γ0 u_k + Γ1 u_{k+1}.
    """
    a = np.array([[0.0, 1.0], [-(omega**2), -2.0 * xi * omega]])
    b = np.array([0.0, omega**2])
    m = np.zeros((4, 4))
    m[:2, :2] = a * dt
    m[:2, 2] = b * dt
    m[2, 3] = 1.0
    e = linalg.expm(m)
    phi, g1, g2 = e[:2, :2], e[:2, 2], e[:2, 3]
    return phi, g1 - g2, g2


def _responses(
    omega: float, xi: float, dt: float, u: np.ndarray, y0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Position response to ``u`` from (y0, velocity 0), and to a unit initial velocity.

    Parameters
    ----------
    u : (n_samples, n_axes) array, m
    y0 : (n_axes,) array, m

    Returns
    -------
    forced : (n_samples, n_axes) array, m
        Response to u from position y0 at rest.
    free_v : (n_samples,) array, s
        Position response to a unit initial velocity with u = 0 (the same for every axis).
    """
    phi, g0, g1 = _foh_matrices(omega, xi, dt)
    n, n_axes = u.shape
    # One more column: zero input from (0, 1), the response to a unit initial velocity.
    uu = np.concatenate((u, np.zeros((n, 1))), axis=1)
    q0 = np.zeros((2, n_axes + 1))
    q0[0, :n_axes] = y0
    q0[1, n_axes] = 1.0
    out = np.empty_like(uu)
    out[0] = q0[0]
    q1 = phi @ q0 + np.outer(g0, uu[0]) + np.outer(g1, uu[1])
    out[1] = q1[0]
    # With p_k = q_k − Γ1 u_k: p_{k+1} = Φ p_k + β u_k, x_k = p_k[0] + Γ1[0] u_k, a proper
    # second-order filter. By Cayley–Hamilton its output obeys, for k ≥ 2, the ARMA recursion
    # x_k + a1 x_{k−1} + a2 x_{k−2} = b0 u_k + b1 u_{k−1} + b2 u_{k−2}, run by lfilter from
    # the two explicit samples above.
    beta = g0 + phi @ g1
    d = g1[0]
    a1, a2 = -np.trace(phi), float(np.linalg.det(phi))
    b = np.array([d, beta[0] + d * a1, -phi[1, 1] * beta[0] + phi[0, 1] * beta[1] + d * a2])
    a = np.array([1.0, a1, a2])
    if n > 2:
        zi = np.stack(
            (
                b[1] * uu[1] + b[2] * uu[0] - a1 * out[1] - a2 * out[0],
                b[2] * uu[1] - a2 * out[1],
            )
        )
        out[2:], _ = signal.lfilter(b, a, uu[2:], axis=0, zi=zi)
    return out[:, :n_axes], out[:, n_axes]


def second_order_response(
    t: ArrayLike,
    u: ArrayLike,
    omega: float,
    xi: float,
    y0: ArrayLike | None = None,
    v0: ArrayLike | None = None,
) -> np.ndarray:
    """Simulate ``x(s) = ω²/(s² + 2ξωs + ω²) · u(s)`` per axis (Eq. (1), Sec. IV).

    Parameters
    ----------
    t : (n_samples,) array, s
        Uniformly spaced sample times.
    u : (n_samples,) or (n_samples, n_axes) array, m
        Input, taken linear between samples.
    omega : float
        ω, rad/s (> 0).
    xi : float
        ξ (> 0).
    y0 : (n_axes,) array, m, optional
        Initial position (default: u at the first sample).
    v0 : (n_axes,) array, m/s, optional
        Initial velocity (default 0).

    Returns
    -------
    (n_samples,) or (n_samples, n_axes) array, m
        The model's position, shaped like u.
    """
    t_arr, u_arr, _, squeeze = _check_signals(t, u, u)
    y0_arr = u_arr[0] if y0 is None else _axis_vector(y0, u_arr.shape[1], "y0")
    v0_arr = np.zeros(u_arr.shape[1]) if v0 is None else _axis_vector(v0, u_arr.shape[1], "v0")
    _check_parameters(omega, xi)
    dt = float(t_arr[1] - t_arr[0])
    forced, free_v = _responses(float(omega), float(xi), dt, u_arr, y0_arr)
    y = forced + free_v[:, None] * v0_arr[None, :]
    return y[:, 0] if squeeze else y


# ---------------------------------------------------------------------------- the fit
def fit_second_order(
    t: ArrayLike,
    u: ArrayLike,
    y: ArrayLike,
    v0: ArrayLike | None = None,
    *,
    initial: tuple[float, float] | None = None,
    vehicle: int | None = None,
    input_rate: ArrayLike | None = None,
) -> FitResult:
    """Fit (ω, ξ) of ``x = ω²/(s² + 2ξωs + ω²) · u`` to measured data, all axes jointly.

    The model is simulated from the measured initial position ``y[0]`` and velocity ``v0``
    with the measured input (linear between samples), and the output error Σ (y − x)² over all
    samples and axes is minimised by :func:`scipy.optimize.least_squares`, started from the
    best point of a logarithmic grid (ω 0.03–5 rad/s, ξ 0.05–6) unless ``initial`` is given.

    Parameters
    ----------
    t : (n_samples,) array, s
        Uniformly spaced sample times (at least 10 samples).
    u : (n_samples,) or (n_samples, n_axes) array, m
        Input: the position the guidance law puts the vehicle at.
    y : array shaped like u, m
        Measured position.
    v0 : (n_axes,) array, m/s, optional
        Measured initial velocity. If omitted it is fitted too; it enters the output
        linearly and is eliminated in closed form at each (ω, ξ) (variable projection).
    initial : (ω, ξ), optional
        Start of the local solver instead of the grid search.
    vehicle : int, optional
        Vehicle id recorded in the result.
    input_rate : array shaped like u, m/s, optional
        The velocity the vehicle's law also tracks (a velocity feed-forward of its input, as
        a controller given a position and a velocity reference flies: RotorPy's
        ``SE3Control``): the law is then ẍ = ω²(u − x) + 2ξω(u̇ − ẋ), per axis, i.e.
        ``x = ω²(1 + 2ξs/ω)/(s² + 2ξωs + ω²) · u`` with ``input_rate`` as u̇. Without it, Eq. (1)
        as printed.

    Returns
    -------
    FitResult

    Raises
    ------
    ValueError
        Mismatched lengths or shapes, fewer than 10 samples, non-finite values, times not
        increasing uniformly, or a non-positive initial guess.
    """
    t_arr, u_arr, y_arr, _ = _check_signals(t, u, y)
    n_axes = u_arr.shape[1]
    if input_rate is not None:  # superposed: the response to u, and 2ξ/ω times that to u̇
        _, _, rate_arr, _ = _check_signals(t, u, input_rate)
        inputs = np.concatenate((u_arr, rate_arr), axis=1)
    else:
        inputs = u_arr
    v0_arr = None if v0 is None else _axis_vector(v0, n_axes, "v0")
    if initial is not None:
        _check_parameters(*initial)
    dt = float(t_arr[1] - t_arr[0])
    y0 = y_arr[0]
    lower = np.log([_OMEGA_MIN, _XI_BOUNDS[0]])
    upper = np.log([_OMEGA_MAX_NYQUIST * math.pi / dt, _XI_BOUNDS[1]])

    start0 = np.concatenate((y0, np.zeros(inputs.shape[1] - n_axes)))

    def model(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        forced, free_v = _responses(float(theta[0]), float(theta[1]), dt, inputs, start0)
        if inputs.shape[1] > n_axes:
            forced = forced[:, :n_axes] + 2.0 * theta[1] / theta[0] * forced[:, n_axes:]
        if v0_arr is not None:
            vel = v0_arr
        else:  # least-squares initial velocity per axis, given (ω, ξ)
            denom = float(free_v @ free_v)
            vel = (free_v @ (y_arr - forced)) / denom if denom > 0 else np.zeros(n_axes)
        return forced + free_v[:, None] * vel[None, :], vel

    def residual(log_theta: np.ndarray) -> np.ndarray:
        x, _ = model(np.exp(log_theta))
        return (x - y_arr).ravel()

    if initial is None:
        best, start = math.inf, (POLYTOPE_NOMINAL[0], POLYTOPE_NOMINAL[1])
        for w in _GRID_OMEGA[np.log(_GRID_OMEGA) < upper[0]]:
            for z in _GRID_XI:
                r = residual(np.log([w, z]))
                cost = float(r @ r)
                if cost < best:
                    best, start = cost, (float(w), float(z))
    else:
        start = (float(initial[0]), float(initial[1]))
    x_start = np.clip(np.log(start), lower + 1e-9, upper - 1e-9)

    sol = optimize.least_squares(
        residual,
        x_start,
        bounds=(lower, upper),
        method="trf",
        x_scale=1.0,
        ftol=1e-14,
        xtol=1e-14,
        gtol=1e-14,
        max_nfev=2000,
    )
    omega, xi = (float(v) for v in np.exp(sol.x))
    x, vel = model(np.array([omega, xi]))
    err = x - y_arr
    sse = float(np.sum(err**2))
    sst = float(np.sum((y_arr - y_arr.mean(axis=0)) ** 2))
    sst_track = float(np.sum((y_arr - u_arr) ** 2))
    return FitResult(
        omega=omega,
        xi=xi,
        rmse=math.sqrt(sse / err.size),
        max_error=float(np.max(np.abs(err))),
        r2=1.0 - sse / sst if sst > 0 else math.nan,
        r2_tracking=1.0 - sse / sst_track if sst_track > 0 else math.nan,
        velocity0=tuple(float(v) for v in vel),
        n_samples=int(t_arr.size),
        n_axes=int(n_axes),
        t_start=float(t_arr[0]),
        t_end=float(t_arr[-1]),
        vehicle=vehicle,
        success=bool(sol.success),
        message=str(sol.message),
        at_bound=bool(
            np.any(np.isclose(sol.x, lower, atol=1e-6) | np.isclose(sol.x, upper, atol=1e-6))
        ),
    )


# ---------------------------------------------------------------------------- validation
def _check_parameters(omega: float, xi: float) -> None:
    for name, value in (("omega", omega), ("xi", xi)):
        if not (
            isinstance(value, int | float | np.floating) and math.isfinite(value) and value > 0
        ):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _axis_vector(v: ArrayLike, n_axes: int, name: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
    if arr.shape != (n_axes,):
        raise ValueError(f"{name} must have one value per axis ({n_axes}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def _check_signals(
    t: ArrayLike, u: ArrayLike, y: ArrayLike
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Arrays t (n,), u and y (n, n_axes); whether the input was one axis (n,)."""
    t_arr = np.asarray(t, dtype=np.float64)
    u_arr = np.asarray(u, dtype=np.float64)
    y_arr = np.asarray(y, dtype=np.float64)
    if t_arr.ndim != 1:
        raise ValueError(f"t must be one-dimensional (n_samples,), got shape {t_arr.shape}")
    squeeze = u_arr.ndim == 1
    if u_arr.ndim not in (1, 2):
        raise ValueError(f"u must be (n_samples,) or (n_samples, n_axes), got shape {u_arr.shape}")
    if u_arr.shape[0] != t_arr.size:
        raise ValueError(f"u has {u_arr.shape[0]} samples but t has {t_arr.size}")
    if y_arr.shape != u_arr.shape:
        raise ValueError(f"y has shape {y_arr.shape} but u has shape {u_arr.shape}")
    if t_arr.size < 10:
        raise ValueError(f"need at least 10 samples, got {t_arr.size}")
    for name, arr in (("t", t_arr), ("u", u_arr), ("y", y_arr)):
        bad = ~np.isfinite(arr)
        if np.any(bad):
            first = int(np.argmax(bad.reshape(arr.shape[0], -1).any(axis=1)))
            raise ValueError(f"{name} is not finite (first at sample {first})")
    steps = np.diff(t_arr)
    dt = float(np.mean(steps))
    if not dt > 0 or np.max(np.abs(steps - dt)) > _UNIFORM_RTOL * dt:
        raise ValueError("t must increase with a uniform step (resample the data first)")
    if squeeze:
        u_arr, y_arr = u_arr[:, None], y_arr[:, None]
    return t_arr, u_arr, y_arr, squeeze
