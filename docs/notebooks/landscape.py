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
# # An energy landscape with barriers
#
# At k = 5, w = 0.8 (classical) the shell has two stable states. Deflation finds every
# equilibrium from the undeformed shape without tracing; the energy along d (the
# stationary points of E at prescribed d) joins them, and the barrier between the two
# minima is the rise to the saddle. Contact-free, one coarse mesh.

# %%
import warnings

import matplotlib.pyplot as plt

import casshell
from casshell.viz.landscape import landscape_figure

with warnings.catch_warnings():  # (deflation is contact-free: it says where the sheet
    warnings.simplefilter("ignore", casshell.CasshellWarning)  # would pass through itself)
    eq = casshell.equilibria("volvox", "classical", n=100, params={"k": 5.0, "w": 0.8},
                             levels=1, max_solves=24)
for e in eq:
    print(f"d = {e.d:.5f}  E = {e.energy:.6f}  stable = {e.stable}  "
          f"passes through itself: {e.interpenetrates}")
for b in eq.barriers():
    print(b)

# %%
prof = casshell.energy_profile("volvox", "classical", n=100, params={"k": 5.0, "w": 0.8},
                               found=eq, max_points=80)
fig = landscape_figure(prof)
plt.show()
