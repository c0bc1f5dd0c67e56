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
# # The shell theories against the 3D body
#
# Which theory is closer to the incompressible neo-Hookean body that both approximate?
# casshell solves the axisymmetric 3D body (Q2 elements through the thickness) with the
# same intrinsic geometry and compares d and the energy with the classical and the
# large-bending shells. Coarse meshes (64 x 2 elements) keep this quick; the error bars
# come from the halved meshes.

# %%
import matplotlib.pyplot as plt

import casshell

body = casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=64, nz=2)
print(f"3D: d = {body.d:.5f} +- {body.error.d:.1e}, stable: {body.n_negative == 0}")
cmp = casshell.compare_shells(body, n=200)
rows = list(cmp.shells.values())
for row in rows:
    print(f"{row.model:>14}: d = {row.d:.5f}  (shell - 3D: {row.d_minus_3d:+.2e} "
          f"+- {row.difference.d:.1e})")

# %%
fig, ax = plt.subplots(figsize=(5.5, 3.5))
names = ["3D"] + [r.model for r in rows]
values = [body.d] + [r.d for r in rows]
ax.bar(names, values, color=["0.4", "tab:blue", "tab:red"][:len(values)])
ax.set_ylim(min(values) * 0.98, max(values) * 1.01)
ax.set_ylabel("posterior displacement d")
ax.set_title("k = 2, w = 0.2")
plt.show()
