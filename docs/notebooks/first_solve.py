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
# # A first solve and its error bar
#
# One equilibrium of the Volvox scene (the paper's section IV) in the large-bending
# theory: the posterior hemisphere's intrinsic curvature raised to `k = 5` over a bend
# region of width `w = 0.6`. casshell solves the discretised KKT equations on three
# nested meshes (n, n/2, n/4) and reports the extrapolated value with the difference of
# the extrapolations as its error bar. A coarse mesh here (n = 200) keeps it quick.

# %%
import matplotlib.pyplot as plt

import casshell
from casshell.viz.shapes import profile_figure, shape_figure

sol = casshell.solve("volvox", "large-bending", n=200, params={"k": 5.0, "w": 0.6},
                     contact=False)
print(f"d = {sol.d:.8f} +- {sol.error.d:.1e}   (method {sol.error.method})")
print(f"E = {sol.energy:.8f} +- {sol.error.energy:.1e}")
print(f"on the n = {sol.n} mesh alone: d = {sol.d_mesh:.8f}")
print(f"stable: {sol.n_negative == 0}; {sol.seconds * 1e3:.0f} ms")

# %% [markdown]
# The error bar is an estimate of the discretisation error of the best value. It is
# honest when it covers the difference from a much finer solve:

# %%
fine = casshell.solve("volvox", "large-bending", n=800, params={"k": 5.0, "w": 0.6},
                      contact=False)
print(f"|d(200) - d(800)| = {abs(sol.d - fine.d):.1e}, bar at n = 200: {sol.error.d:.1e}")

# %% [markdown]
# The shape (the meridional section with the shell's thickness) and the strains along
# the undeformed arclength s:

# %%
fig = shape_figure([sol], title="large-bending, k = 5, w = 0.6")
plt.show()

# %%
fig = profile_figure([sol], "es")
plt.show()
