"""The layout of the discrete problem: where every unknown, cell and constraint lives.

Every index into an unknown vector, a multiplier vector or a stacked kernel output is
computed here and nowhere else (the role scikit-fem's element-to-dof map plays for
assembly).  The unknowns of the box scheme on ``n`` intervals are

* ``rt``, ``psit`` at the ``n + 1`` nodes and ``fs`` at the ``n`` interval midpoints:
  ``x = [rt, psit, fs]`` (:class:`Layout`);
* one compatibility constraint per interval, with multiplier ``lam_i``;
* one cell (interval ``i``) couples the five unknowns :data:`LOCAL`:
  ``rt_i, rt_{i+1}, psit_i, psit_{i+1}, fs_i`` (:attr:`Layout.cell_dofs`).

Newton's method works on ``z = (x_free, lam)``, the unknowns not fixed by the pole
conditions followed by the multipliers (:class:`KKTLayout`).  Stacked outputs of the
per-cell kernels and of the per-interval data are described by :class:`Blocks` (named
row blocks), so that a new row (a contact gap, a null vector) is one more name.

The layout also owns the one quantity every analysis asks for that is a function of
the unknowns alone: the deformed ``zt`` and the posterior displacement ``d``
(:meth:`Layout.deformed_z`, :meth:`Layout.d_gradient`).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

__all__ = ["LOCAL", "Blocks", "Layout", "KKTLayout", "Unknowns"]

#: one cell's unknowns, in the order of the cell kernels' argument ``u``
LOCAL = ("rt0", "rt1", "psit0", "psit1", "fs")


class Unknowns(NamedTuple):
    """The unknowns of one mesh by name (views of the unknown vector)."""

    rt: np.ndarray
    psit: np.ndarray
    fs: np.ndarray


class Blocks:
    """Named blocks of rows of a stacked vector or matrix, in order.

    ``Blocks(("grad", 5), ("g", 1))["g"]`` is ``slice(5, 6)``; ``size`` the total;
    :meth:`flat` the positions of a block's entries in the row-major flattening of a
    ``(size, n)`` array (one column per cell)."""

    def __init__(self, *blocks: tuple[str, int]):
        self.names = tuple(name for name, _ in blocks)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"repeated block names in {self.names}")
        self._slices, start = {}, 0
        for name, size in blocks:
            self._slices[name] = slice(start, start + int(size))
            start += int(size)
        self.size = start

    def __getitem__(self, name: str) -> slice:
        return self._slices[name]

    def __contains__(self, name: str) -> bool:
        return name in self._slices

    def row(self, name: str) -> int:
        """The single row of a block of size one."""
        sl = self._slices[name]
        if sl.stop - sl.start != 1:
            raise ValueError(f"block {name!r} has {sl.stop - sl.start} rows")
        return sl.start

    def flat(self, name: str, n: int) -> np.ndarray:
        """Positions of the block's entries in a row-major ``(size, n)`` array, shape
        ``(rows of the block, n)``."""
        sl = self._slices[name]
        return np.arange(sl.start, sl.stop)[:, None] * n + np.arange(n)[None, :]

    def split(self, out: np.ndarray) -> dict[str, np.ndarray]:
        """The blocks of a stacked array (first axis), by name (views)."""
        return {name: out[sl] for name, sl in self._slices.items()}


@dataclass(frozen=True)
class Layout:
    """Unknowns ``x = [rt (n+1), psit (n+1), fs (n)]`` and constraints of ``n`` intervals."""

    n: int

    @property
    def nx(self) -> int:
        return 3 * self.n + 2

    @property
    def m(self) -> int:
        """Number of constraints (one compatibility relation per interval)."""
        return self.n

    @cached_property
    def fields(self) -> dict[str, slice]:
        n = self.n
        return {"rt": slice(0, n + 1), "psit": slice(n + 1, 2 * n + 2),
                "fs": slice(2 * n + 2, 3 * n + 2)}

    @property
    def nodal(self) -> slice:
        """The nodal unknowns (rt and psit): the shape, without the stretches."""
        return slice(0, self.fields["psit"].stop)

    def split(self, x) -> Unknowns:
        """(rt, psit, fs) of an unknown vector (views)."""
        x = np.asarray(x, dtype=float).ravel()
        f = self.fields
        return Unknowns(x[f["rt"]], x[f["psit"]], x[f["fs"]])

    def join(self, rt, psit, fs) -> np.ndarray:
        """The unknown vector of nodal ``rt, psit`` and midpoint ``fs``."""
        return np.concatenate([np.asarray(rt, float).ravel(), np.asarray(psit, float).ravel(),
                               np.asarray(fs, float).ravel()])

    def node_dofs(self, node: int) -> tuple[int, int]:
        """Indices of (rt, psit) at a node (negative: counted from the last node)."""
        j = node % (self.n + 1)
        return self.fields["rt"].start + j, self.fields["psit"].start + j

    @cached_property
    def cell_dofs(self) -> np.ndarray:
        """Global index of each cell's local unknowns (:data:`LOCAL`), shape (5, n)."""
        i = np.arange(self.n)
        f = self.fields
        out = np.stack([f["rt"].start + i, f["rt"].start + i + 1, f["psit"].start + i,
                        f["psit"].start + i + 1, f["fs"].start + i])
        out.setflags(write=False)
        return out

    def cell_values(self, x: np.ndarray) -> np.ndarray:
        """The cells' local unknowns of x, shape (5, n)."""
        return np.asarray(x, dtype=float)[self.cell_dofs]

    def assemble(self, cell_terms: np.ndarray) -> np.ndarray:
        """Sum per-cell terms of shape (5, n) into a vector over the unknowns."""
        return np.bincount(self.cell_dofs.ravel(), weights=np.asarray(cell_terms).ravel(),
                           minlength=self.nx)

    @cached_property
    def midline_keys(self) -> np.ndarray:
        """Position of each unknown along the midline: node i's rt and psit, then interval
        i's fs (and its multiplier, :meth:`multiplier_keys`)."""
        i = np.arange(self.n + 1)
        return self.join(4 * i, 4 * i + 1, 4 * i[:-1] + 2).astype(np.int64)

    @cached_property
    def multiplier_keys(self) -> np.ndarray:
        return 4 * np.arange(self.n, dtype=np.int64) + 3

    # --------------------------------------------------------------- resampling
    def resample(self, x: np.ndarray, nodes: np.ndarray, new: "Layout",
                 new_nodes: np.ndarray) -> np.ndarray:
        """Unknowns on ``new_nodes`` interpolated (linearly) from x on ``nodes``."""
        u = self.split(x)
        sm, new_sm = _midpoints(nodes), _midpoints(new_nodes)
        return new.join(np.interp(new_nodes, nodes, u.rt), np.interp(new_nodes, nodes, u.psit),
                        np.interp(new_sm, sm, u.fs))

    def resample_multipliers(self, lam: np.ndarray, nodes: np.ndarray,
                             new_nodes: np.ndarray) -> np.ndarray:
        """Multipliers interpolated between meshes (in casshell's scaling they are O(1)
        per interval, independent of n)."""
        return np.interp(_midpoints(new_nodes), _midpoints(nodes), lam)

    # --------------------------------------------------------------- d
    def deformed_z(self, nodes: np.ndarray, x: np.ndarray, z_end: float) -> np.ndarray:
        """zt at the nodes (``zt' = fs sin psit``, eq:drz, midpoint rule) with the last
        node held at ``z_end``."""
        u = self.split(x)
        dz = np.diff(nodes) * u.fs * np.sin(0.5 * (u.psit[1:] + u.psit[:-1]))
        return z_end - np.concatenate([np.cumsum(dz[::-1])[::-1], [0.0]])

    def d_gradient(self, nodes: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Gradient of ``d = zt(0) - z(0) = const - sum h fs sin(psit_m)`` with respect to x."""
        u = self.split(x)
        h = np.diff(nodes)
        pm = 0.5 * (u.psit[1:] + u.psit[:-1])
        c = -0.5 * h * u.fs * np.cos(pm)
        psit = np.zeros(self.n + 1)
        psit[:-1] += c
        psit[1:] += c
        return self.join(np.zeros(self.n + 1), psit, -h * np.sin(pm))


def _midpoints(nodes: np.ndarray) -> np.ndarray:
    return 0.5 * (nodes[1:] + nodes[:-1])


class KKTLayout:
    """``z = (x_free, lam)`` for a :class:`Layout` with the unknowns ``fixed`` (a boolean
    mask over x) held by boundary conditions: what Newton's method solves for."""

    def __init__(self, layout: Layout, fixed: np.ndarray):
        self.layout = layout
        self.fixed = np.asarray(fixed, dtype=bool)
        self.free_idx = np.flatnonzero(~self.fixed)
        self.fix_idx = np.flatnonzero(self.fixed)
        self.nf, self.m = len(self.free_idx), layout.m
        self.N = self.nf + self.m
        zmap = -np.ones(layout.nx, dtype=int)
        zmap[self.free_idx] = np.arange(self.nf)
        self.cell_z = zmap[layout.cell_dofs]  # (5, n): z index of each local unknown, -1 fixed
        self.lam_idx = self.nf + np.arange(self.m)  # z index of each cell's multiplier

    def z_from(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(x)[self.free_idx], np.asarray(lam)])

    def x_from(self, z: np.ndarray, xfix: np.ndarray) -> np.ndarray:
        x = np.empty(self.layout.nx)
        x[self.free_idx] = z[: self.nf]
        x[self.fix_idx] = xfix
        return x

    def multipliers(self, z: np.ndarray) -> np.ndarray:
        return z[self.nf: self.N]

    def primal(self, z: np.ndarray) -> np.ndarray:
        return z[: self.nf]

    def band_keys(self) -> np.ndarray:
        """Midline position of each unknown of z (in this order the KKT matrix is banded)."""
        return np.concatenate([self.layout.midline_keys[self.free_idx], self.layout.multiplier_keys])

    def weights(self) -> np.ndarray:
        """Arclength metric on w = (z, mu): RMS of the shape unknowns and the parameter;
        the multipliers do not count."""
        w = np.zeros(self.N + 1)
        w[: self.nf] = 1.0 / self.nf
        w[-1] = 1.0
        return w
