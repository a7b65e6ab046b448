"""Robust H∞ filter synthesis over a polytope by LMIs: Eqs. (20)-(22) and App. B.

Every design of this package (Prop. 1 as the paper states it, its structured variant, the
fault-sensitive design and the textbook robust filter of :mod:`formation_dfd.synthesis.plant`)
is one instance of a single problem. The closed-loop error system at vertex j, on the state
x = (x_P, x_F) with the n_F filter states last, is affine in two decision matrices::

    x' = (A0_j + Γ K Ck_j) x + (B0_j + Γ K Dk_j) w,      z = (C0_j - F Γ^T) x,

with Γ = [0; I_nF]. K collects the filter's gains that multiply known signals (for the full
filter of Eq. (13), K = [B_F, A_F] acting on [C q; q̂], Eq. (23)); F = C_F when the filter's output
matrix is free, absent when it is fixed (structured designs). The goal is the smallest γ with
||T_wz||∞ < γ at every point of the polytope (Eq. (20)).

Two sufficient LMI conditions are offered (docs/design.md, section 2, derives both):

* ``quadratic``: one Lyapunov matrix P for all vertices, the bounded-real lemma (Eq. (21)) made
  linear by the change of variables K̂ = P22 K under the structure P21 = P22 Φ.
* ``slack``: a Lyapunov matrix X_j per vertex and one slack matrix V shared by all (Tuan,
  Apkarian and Nguyen 2003, App. B): Finsler's lemma applied to Eq. (21) with the multiplier
  G = [V^T; μ E^T V^T] gives, per vertex::

      [[-(V + V^T),  V^T 𝒜_j + X_j E - μ V E],
       [     *,      R_j + μ (E^T V^T 𝒜_j + 𝒜_j^T V E)]]  < 0,        X_j > 0,

  𝒜_j = [A_j, B_j, 0], E = [I, 0, 0], R_j = [[0, 0, C_j^T], [0, -γ² I, 0], [C_j, 0, -I]],
  made linear by K̂ = V22^T K under V21 = V22 Φ. μ > 0 is fixed (the paper's μ_i); for μ large
  the slack condition holds wherever the quadratic one does (V = P/μ), which is why a μ search
  makes it at least as good.

Φ (n_F x n_P) says which plant states the filter's states stand for (V21 = V22 Φ); for a
full-order filter (n_F = n_P, Φ = I) this is no restriction: a change of the filter's coordinates
reaches it whenever V21 is invertible.

The solver is cvxpy with Clarabel. A solver's "optimal" is not a certificate: every solution is
re-checked in NumPy (:func:`lmi_matrices`, and :mod:`formation_dfd.synthesis.certify`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from formation_dfd.errors import DesignError

__all__ = [
    "DesignError",
    "FilterProblem",
    "FilterSolution",
    "FilterVertex",
    "Method",
    "MuTrial",
    "lmi_matrices",
    "solve",
    "sweep_mu",
    "vertex_problem",
]

Method = Literal["slack", "quadratic"]
Objective = Literal["gamma", "margin"]

STRICTNESS = 1e-7
"""ε of the strict inequalities M < 0 posed as M ⪯ -ε I (and X ⪰ ε I)."""

_ACCEPTED = {"optimal", "optimal_inaccurate"}


def _matrix(value: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.atleast_2d(np.asarray(value, dtype=float))
    if arr.ndim != 2:
        raise DesignError(f"{name} must be a matrix (got shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        raise DesignError(f"{name} holds a non-finite entry")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class FilterVertex:
    """The closed-loop error system at one vertex, affine in (K, F); see the module docstring.

    Shapes: a0 (n, n), b0 (n, m), c0 (p, n), ck (k, n), dk (k, m); n = n_P + n_F.
    """

    a0: NDArray[np.float64]
    b0: NDArray[np.float64]
    c0: NDArray[np.float64]
    ck: NDArray[np.float64]
    dk: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("a0", "b0", "c0", "ck", "dk"):
            object.__setattr__(self, name, _matrix(getattr(self, name), name))
        n = self.a0.shape[0]
        checks = {
            "a0": self.a0.shape == (n, n),
            "b0": self.b0.shape[0] == n,
            "c0": self.c0.shape[1] == n,
            "ck": self.ck.shape[1] == n,
            "dk": self.dk.shape == (self.ck.shape[0], self.b0.shape[1]),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise DesignError(f"vertex matrices do not fit together: {', '.join(bad)}")


@dataclass(frozen=True, eq=False)
class FilterProblem:
    """A polytopic filtering problem: vertices, filter size and structure.

    Parameters
    ----------
    vertices
        The closed-loop data at each vertex of the polytope (its convex hull is covered).
    n_filter
        n_F, the number of filter states (the last n_F states of every vertex system).
    embedding
        Φ, shape (n_F, n_P): V21 = V22 Φ (and P21 = P22 Φ). Default: the last n_F plant states.
    free_output
        Whether F = C_F is a decision matrix (z = C0 x - F x_F); False for a fixed output.
    """

    vertices: tuple[FilterVertex, ...]
    n_filter: int
    embedding: NDArray[np.float64] | None = None
    free_output: bool = True
    labels: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        verts = tuple(self.vertices)
        if not verts:
            raise DesignError("a design problem needs at least one vertex")
        object.__setattr__(self, "vertices", verts)
        first = verts[0]
        shapes = (first.a0.shape, first.b0.shape, first.c0.shape, first.ck.shape)
        for j, v in enumerate(verts[1:], start=2):
            if (v.a0.shape, v.b0.shape, v.c0.shape, v.ck.shape) != shapes:
                raise DesignError(f"vertex {j} has other shapes than vertex 1")
        n = first.a0.shape[0]
        if not 0 < self.n_filter < n:
            raise DesignError(f"n_filter must lie in 1..{n - 1} (got {self.n_filter})")
        n_p = n - self.n_filter
        phi = (
            np.hstack([np.zeros((self.n_filter, n_p - self.n_filter)), np.eye(self.n_filter)])
            if self.embedding is None
            else _matrix(self.embedding, "embedding")
        )
        if phi.shape != (self.n_filter, n_p):
            raise DesignError(f"embedding must have shape {(self.n_filter, n_p)}")
        object.__setattr__(self, "embedding", phi)
        if not self.labels:
            object.__setattr__(self, "labels", tuple(f"vertex {j}" for j in range(len(verts))))

    @property
    def n_states(self) -> int:
        return self.vertices[0].a0.shape[0]

    @property
    def n_plant(self) -> int:
        return self.n_states - self.n_filter

    @property
    def n_inputs(self) -> int:
        return self.vertices[0].b0.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.vertices[0].c0.shape[0]

    @property
    def n_gain_rows(self) -> int:
        return self.vertices[0].ck.shape[0]

    def gamma_matrix(self) -> NDArray[np.float64]:
        """Γ = [0; I_nF], shape (n, n_F)."""
        return np.vstack([np.zeros((self.n_plant, self.n_filter)), np.eye(self.n_filter)])

    def closed_loop(
        self, vertex: FilterVertex, k: ArrayLike, f: ArrayLike | None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(A, B, C) of the error system at one vertex for given K and F."""
        g = self.gamma_matrix()
        k_ = np.asarray(k, dtype=float).reshape(self.n_filter, self.n_gain_rows)
        a = vertex.a0 + g @ k_ @ vertex.ck
        b = vertex.b0 + g @ k_ @ vertex.dk
        c = vertex.c0.copy()
        if self.free_output:
            f_ = np.asarray(f, dtype=float).reshape(self.n_outputs, self.n_filter)
            c = c - f_ @ g.T
        return a, b, c


@dataclass(frozen=True, eq=False)
class FilterSolution:
    """A solved design: the filter's decision matrices, γ and the solver's variables.

    ``variables`` holds the numerical values of the LMI's unknowns (X_j, V or P, K̂, F, γ²),
    from which :func:`lmi_matrices` rebuilds the LMIs for certification.
    """

    method: Method
    mu: float | None
    gamma: float
    k: NDArray[np.float64]  # (n_F, k) the gains K
    f: NDArray[np.float64] | None  # (p, n_F) C_F, or None when fixed
    margin: float  # the t of M ⪯ -t I that the solution reached (> 0)
    status: str
    solver: str
    solve_time_s: float
    variables: dict[str, NDArray[np.float64] | list[NDArray[np.float64]]]


def _sym(m):
    return 0.5 * (m + m.T)


def _blocks(problem: FilterProblem, vertex: FilterVertex, lib, x, v_or_p, k_hat, f, g2, mu):
    """The LMI matrix of one vertex, for cvxpy expressions (lib = cp) or arrays (lib = np).

    The one place the LMIs are written: solve() builds them from cvxpy variables and
    lmi_matrices() from the solution's numbers, so the certificate checks what was solved.
    """
    n, m, p = problem.n_states, problem.n_inputs, problem.n_outputs
    phi = problem.embedding
    lift = np.vstack([phi.T, np.eye(problem.n_filter)])  # [Φ^T; I]: V^T Γ = lift V22^T
    c = vertex.c0 if f is None else vertex.c0 - f @ problem.gamma_matrix().T
    # V^T A(K) = V^T A0 + [Φ^T; I] K̂ Ck, the same for B; P A(K) likewise.
    va = v_or_p.T @ vertex.a0 + lift @ k_hat @ vertex.ck
    vb = v_or_p.T @ vertex.b0 + lift @ k_hat @ vertex.dk
    z_nm, z_np, z_mp = np.zeros((n, m)), np.zeros((n, p)), np.zeros((m, p))
    eye_m, eye_p = np.eye(m), np.eye(p)
    bmat = np.block if lib is np else lib.bmat
    if x is None:  # quadratic: P is v_or_p, Eq. (21) directly
        return bmat(
            [
                [va + va.T, vb, c.T],
                [vb.T, -g2 * eye_m, z_mp],
                [c, z_mp.T, -eye_p],
            ]
        )
    # slack: rows/cols (slack n | x n | w m | z p); 𝒜 = [A B 0], E = [I 0 0]
    va_full = bmat([[va, vb, z_np]])  # V^T 𝒜, n x (n+m+p)
    xe = bmat([[x, z_nm, z_np]])  # X E
    ve = bmat([[v_or_p, z_nm, z_np]])  # V E
    r = bmat(
        [
            [np.zeros((n, n)), z_nm, c.T],
            [z_nm.T, -g2 * eye_m, z_mp],
            [c, z_mp.T, -eye_p],
        ]
    )
    etva = bmat([[va_full], [np.zeros((m + p, n + m + p))]])  # E^T W^T 𝒜
    # The balanced form (section 2 of docs/design.md): W = μ V and the congruence
    # diag(√μ I, I) turn the slack LMI into [[-(W + Wᵀ), Wᵀ𝒜/√μ + √μ (X - W) E], [*, R +
    # sym(Eᵀ Wᵀ 𝒜)]], the same feasible set for each μ, with entries of order one as μ grows
    # (where W = X = P recovers the quadratic LMI); mu is the pair (√μ, 1/√μ).
    root, inv_root = mu
    lower = r + (etva + etva.T)
    upper = inv_root * va_full + root * (xe - ve)
    return bmat([[-(v_or_p + v_or_p.T), upper], [upper.T, lower]])


def lmi_matrices(problem: FilterProblem, solution: FilterSolution) -> list[NDArray[np.float64]]:
    """The vertex LMIs rebuilt in NumPy from a solution's numbers (symmetrised), in vertex order.

    Each must be negative definite for the certificate; for the slack method, so must -X_j.
    """
    var = solution.variables
    g2 = float(np.asarray(var["gamma2"]))
    f = None if solution.f is None else np.asarray(var["F"])
    k_hat = np.asarray(var["K_hat"])
    out = []
    for j, vertex in enumerate(problem.vertices):
        if solution.method == "quadratic":
            mat = _blocks(problem, vertex, np, None, np.asarray(var["P"]), k_hat, f, g2, 0.0)
        else:
            x_j = np.asarray(var["X"][j])
            root = float(np.sqrt(solution.mu))
            w = np.asarray(var["V"])
            mat = _blocks(problem, vertex, np, x_j, w, k_hat, f, g2, (root, 1.0 / root))
        out.append(_sym(mat))
    return out


def _structured(problem: FilterProblem, cp, symmetric_22: bool):
    """V (or P) = [[V11, V12], [V22 Φ, V22]] as a cvxpy expression, and V22."""
    n_p, n_f = problem.n_plant, problem.n_filter
    if symmetric_22:
        p11 = cp.Variable((n_p, n_p), symmetric=True, name="P11")
        p22 = cp.Variable((n_f, n_f), symmetric=True, name="P22")
        p21 = p22 @ problem.embedding
        return cp.bmat([[p11, p21.T], [p21, p22]]), p22
    v11 = cp.Variable((n_p, n_p), name="V11")
    v12 = cp.Variable((n_p, n_f), name="V12")
    v22 = cp.Variable((n_f, n_f), name="V22")
    return cp.bmat([[v11, v12], [v22 @ problem.embedding, v22]]), v22


@dataclass(eq=False)
class _Program:
    """One compiled cvxpy problem; μ (and γ for the margin objective) are Parameters, so a μ
    search or a γ bisection re-solves without re-compiling (cvxpy's DPP cache)."""

    owner: FilterProblem  # held, so that its id() in the cache key cannot be reused
    cvx: object  # the cvxpy Problem
    mu: object
    gamma2: object
    k_hat: object
    f: object
    v22: object
    vp: object
    xs: list
    t: object


_PROGRAMS: dict[tuple, _Program] = {}
_MAX_PROGRAMS = 64


def _program(problem: FilterProblem, method: Method, objective: Objective) -> _Program:
    key = (id(problem), method, objective)
    cached = _PROGRAMS.get(key)
    if cached is not None and cached.owner is problem:
        return cached
    import cvxpy as cp

    n, n_f, p = problem.n_states, problem.n_filter, problem.n_outputs
    k_hat = cp.Variable((n_f, problem.n_gain_rows), name="K_hat")
    f = cp.Variable((p, n_f), name="F") if problem.free_output else None
    mu = (
        cp.Parameter(nonneg=True, name="sqrt_mu", value=1.0),
        cp.Parameter(nonneg=True, name="inv_sqrt_mu", value=1.0),
    )
    if objective == "margin":
        g2 = cp.Parameter(nonneg=True, name="gamma2", value=1.0)
        t = cp.Variable(name="t")
    else:
        g2 = cp.Variable(nonneg=True, name="gamma2")
        t = STRICTNESS
    constraints = []
    xs: list = []
    if method == "quadratic":
        vp, v22 = _structured(problem, cp, symmetric_22=True)
        constraints.append(_sym(vp) >> t * np.eye(n))
        mats = [_blocks(problem, v, cp, None, vp, k_hat, f, g2, 0.0) for v in problem.vertices]
    else:
        vp, v22 = _structured(problem, cp, symmetric_22=False)
        mats = []
        for j, vertex in enumerate(problem.vertices):
            x_j = cp.Variable((n, n), symmetric=True, name=f"X{j}")
            xs.append(x_j)
            constraints.append(x_j >> t * np.eye(n))
            mats.append(_blocks(problem, vertex, cp, x_j, vp, k_hat, f, g2, mu))
    for mat in mats:
        constraints.append(_sym(mat) << -t * np.eye(mat.shape[0]))
    if objective == "margin":
        constraints.append(t <= 1.0)  # the -I block caps the margin at 1 anyway
        goal = cp.Maximize(t)
    else:
        goal = cp.Minimize(g2)
    prog = _Program(
        owner=problem,
        cvx=cp.Problem(goal, constraints),
        mu=mu,
        gamma2=g2,
        k_hat=k_hat,
        f=f,
        v22=v22,
        vp=vp,
        xs=xs,
        t=t,
    )
    if len(_PROGRAMS) >= _MAX_PROGRAMS:
        _PROGRAMS.clear()
    _PROGRAMS[key] = prog
    return prog


def solve(
    problem: FilterProblem,
    *,
    method: Method = "slack",
    mu: float = 1.0,
    gamma: float | None = None,
    objective: Objective = "gamma",
    solver: str = "CLARABEL",
) -> FilterSolution:
    """Solve the design LMIs: minimise γ, or at a fixed γ maximise the margin.

    Parameters
    ----------
    problem : FilterProblem
    method : {"slack", "quadratic"}
        Slack-variable LMI of Prop. 1 / App. B, or one Lyapunov matrix for all vertices.
    mu : float
        μ > 0 of the slack LMI (unused by ``quadratic``).
    gamma : float, optional
        Fixed γ (objective ``margin``); None to minimise γ.
    objective : {"gamma", "margin"}
        ``gamma``: min γ² subject to the LMIs ⪯ -ε I. ``margin``: at the fixed ``gamma``,
        maximise t with every LMI ⪯ -t I and X_j, P ⪰ t I (Lyapunov matrices away from
        singular: the conditioned design); a t below ε means the LMIs are infeasible at that γ.
    solver : str
        A cvxpy SDP solver name; Clarabel by default.

    Returns
    -------
    FilterSolution

    Raises
    ------
    DesignError
        When the LMIs are infeasible, the solver fails, or the filter cannot be recovered.
    """
    import time
    import warnings

    import cvxpy as cp

    if method not in ("slack", "quadratic"):
        raise DesignError(f"method must be 'slack' or 'quadratic' (got {method!r})")
    if method == "slack" and not (np.isfinite(mu) and mu > 0.0):
        raise DesignError(f"mu must be a positive number (got {mu!r})")
    if objective not in ("gamma", "margin"):
        raise DesignError(f"objective must be gamma or margin (got {objective!r})")
    fixed = objective != "gamma"
    if fixed and (gamma is None or not (np.isfinite(gamma) and gamma > 0.0)):
        raise DesignError(f"the {objective} objective needs a fixed, positive gamma")
    prog = _program(problem, method, objective)
    mu_value = float(mu) if method == "slack" else 1.0
    prog.mu[0].value = float(np.sqrt(mu_value))
    prog.mu[1].value = float(1.0 / np.sqrt(mu_value))
    if fixed:
        prog.gamma2.value = float(gamma) ** 2
    cvx = prog.cvx
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            # "Solution may be inaccurate" is kept as the status optimal_inaccurate, and the
            # certificate decides whether the solution is good
            warnings.simplefilter("ignore", UserWarning)
            cvx.solve(solver=solver)
    except cp.error.SolverError as exc:
        raise DesignError(
            f"the SDP solver {solver} failed ({method}, mu = {mu:g}); try another mu or gamma"
        ) from exc
    elapsed = time.perf_counter() - start
    what = "gamma" if gamma is None else f"gamma = {gamma:.6g}"
    margin = float(prog.t.value) if objective == "margin" else STRICTNESS
    # t is free in the margin problem, so it is always solvable: a t below the strictness ε
    # means no solution with every LMI negative definite exists at this γ
    if cvx.status not in _ACCEPTED or (objective == "margin" and not margin >= STRICTNESS):
        status = (
            cvx.status
            if cvx.status not in _ACCEPTED
            else f"infeasible (best margin {margin:.3g} < {STRICTNESS:g})"
        )
        raise DesignError(
            f"the design LMIs are {status} ({method}, mu = {mu:g}, {what}); "
            "relax gamma, try another mu, or shrink the polytope"
        )
    v22_val = np.asarray(prog.v22.value)
    try:
        # slack: K̂ = V22^T K; quadratic: K̂ = P22 K (P22 symmetric)
        k_val = np.linalg.solve(v22_val.T, np.asarray(prog.k_hat.value))
    except np.linalg.LinAlgError as exc:
        raise DesignError("V22 is singular: the filter cannot be recovered") from exc
    gamma_val = float(np.sqrt(prog.gamma2.value)) if not fixed else float(gamma)
    variables: dict = {
        "K_hat": np.array(prog.k_hat.value),
        "gamma2": np.asarray(gamma_val**2),
    }
    if prog.f is not None:
        variables["F"] = np.array(prog.f.value)
    if method == "quadratic":
        variables["P"] = np.array(prog.vp.value)
    else:
        variables["V"] = np.array(prog.vp.value)
        variables["X"] = [np.array(x.value) for x in prog.xs]
    return FilterSolution(
        method=method,
        mu=None if method == "quadratic" else float(mu),
        gamma=gamma_val,
        k=k_val,
        f=None if prog.f is None else np.array(prog.f.value),
        margin=margin,
        status=cvx.status,
        solver=solver,
        solve_time_s=elapsed,
        variables=variables,
    )


def vertex_problem(problem: FilterProblem, index: int) -> FilterProblem:
    """The problem restricted to one vertex (its nominal optimum bounds the robust γ below)."""
    return FilterProblem(
        vertices=(problem.vertices[index],),
        n_filter=problem.n_filter,
        embedding=problem.embedding,
        free_output=problem.free_output,
        labels=(problem.labels[index],),
    )


@dataclass(frozen=True, eq=False)
class MuTrial:
    """One μ of a sweep: its solution, or the error that refused it."""

    mu: float
    solution: FilterSolution | None
    error: str | None = None

    @property
    def gamma(self) -> float | None:
        return None if self.solution is None else self.solution.gamma


def sweep_mu(problem: FilterProblem, mus: Sequence[float], **kwargs) -> list[MuTrial]:
    """The slack LMI solved at each μ (the γ(μ) curve); ``kwargs`` as for :func:`solve`.

    The compiled problem is shared, so the sweep costs one compilation and one solve per μ.
    """
    if not mus:
        raise DesignError("give at least one μ > 0 for the slack LMI's search")
    trials = []
    for mu in mus:
        try:
            trials.append(MuTrial(float(mu), solve(problem, method="slack", mu=mu, **kwargs)))
        except DesignError as exc:
            trials.append(MuTrial(float(mu), None, str(exc)))
    return trials
