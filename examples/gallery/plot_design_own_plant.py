"""
A robust observer for your own polytopic plant
==============================================

App. B of the paper, for any plant known only within a polytope: ``dx/dt = A x + B w``,
``y = C x + D w``, ``z = L x``, with (A, B, C, D, L) anywhere in the convex hull of the
vertices given. :func:`formation_dfd.design_plant` finds the filter
``dx̂/dt = A_F x̂ + B_F y``, ``ẑ = C_F x̂`` that bounds the L2 gain γ from ``w`` to the
estimation error ``z − ẑ`` over the whole polytope (slack-variable LMIs, cvxpy and Clarabel),
and certifies it independently of the solver.
"""

# %%
# The plant: a lightly damped oscillator whose stiffness k ∈ [1, 2] 1/s² and damping
# c ∈ [0.5, 1] 1/s are uncertain (two vertices); w = (force disturbance, position-sensor
# noise), y the noisy position, z the velocity to estimate.
import tempfile
import tomllib
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import formation_dfd as fd


def vertex(k: float, c: float) -> str:
    """One vertex of the polytope: stiffness k (1/s²), damping c (1/s)."""
    return f"""
[[vertex]]
A = [[0.0, 1.0], [{-k}, {-c}]]
B = [[0.0, 0.0], [1.0, 0.0]]
C = [[1.0, 0.0]]
D = [[0.0, 0.3]]
L = [[0.0, 1.0]]
"""


PLANT = 'name = "oscillator, uncertain stiffness and damping"\n' + vertex(1, 0.5) + vertex(2, 1)
print(PLANT)
folder = Path(tempfile.mkdtemp())
(folder / "oscillator.toml").write_text(PLANT)
doc = fd.design_plant(folder / "oscillator.toml", out=folder / "design")
print(sorted(doc))
print("gamma =", doc["gamma"])

# %%
# The filter's matrices, and the error's gain from w over frequency at each vertex: no peak
# above γ (the certificate recomputes the H∞ norms the same way).
filt = doc["filter"]
a_f, b_f, c_f = (np.array(filt[k]) for k in ("A_F", "B_F", "C_F"))
print("A_F =", a_f.round(3).tolist())
w = np.logspace(-2, 2, 400)
fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
for j, vertex in enumerate(tomllib.loads(PLANT)["vertex"]):
    a, b, c, d, el = (np.array(vertex[k]) for k in "ABCDL")
    n, nf = a.shape[0], a_f.shape[0]
    # error system: states (x, x̂), input w, output z - ẑ
    a_e = np.block([[a, np.zeros((n, nf))], [b_f @ c, a_f]])
    b_e = np.vstack([b, b_f @ d])
    c_e = np.hstack([el, -c_f])
    gains = []
    for wk in w:
        h = c_e @ np.linalg.solve(1j * wk * np.eye(n + nf) - a_e, b_e)
        gains.append(np.linalg.svd(h, compute_uv=False)[0])
    ax.semilogx(w, gains, label=f"vertex {j + 1}")
ax.axhline(doc["gamma"], color="k", ls="--", lw=1, label="γ")
ax.set(xlabel="frequency (rad/s)", ylabel="largest singular value", title="error gain w → z − ẑ")
ax.legend()
plt.show()
