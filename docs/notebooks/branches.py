# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Branches, folds, Maxwell points and the lowest-energy path
#
# Invagination as k (the posterior's intrinsic curvature) grows: the branch of
# equilibria of the classical theory at w = 0.8 folds twice, so that between its folds
# three equilibria coexist (two stable, one unstable). casshell follows the branch by
# pseudo-arclength continuation, locates its folds and the Maxwell point where the
# lowest-energy state switches. Contact-free, as the paper's Fig. 5g; coarse meshes.

# %%
import matplotlib.pyplot as plt
import numpy as np

import casshell
from casshell.viz.branches import bifurcation_diagram, energy_diagram

br = casshell.trace("volvox", "classical", "k", 0.0, 8.0, n=128, params={"w": 0.8},
                    contact=False, progress=False)
for f in br.folds:
    print(f"fold at k = {f.value:.6f} +- {f.error.value:.1e}, d = {f.d:.5f}")
mx = casshell.maxwell_points(br)
for m in mx:
    print(f"Maxwell point at k = {m.value:.5f}: d jumps from {m.d_from:.4f} to {m.d_to:.4f}")

# %%
fig = bifurcation_diagram([br], maxwell=mx)
plt.show()

# %% [markdown]
# Every equilibrium at k = 5, with its energy and stability, and the lowest-energy path
# (which jumps at the Maxwell point, not at a fold):

# %%
for e in casshell.equilibria_at(br, 5.0):
    print(f"d = {e.d:.5f}  E = {e.energy:.6f}  stable = {e.stable}  lowest = {e.lowest}")
path = casshell.lowest_path(br, np.linspace(0.0, 8.0, 161))
ks = [p["value"] for p in path]
ds = [p["d"] for p in path]

# %%
fig = energy_diagram([br], maxwell=mx)
fig.axes[0].set_title("energy along the branch")
plt.show()
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(ks, ds, color="k")
ax.set_xlabel("k")
ax.set_ylabel("d of the lowest-energy equilibrium")
plt.show()
