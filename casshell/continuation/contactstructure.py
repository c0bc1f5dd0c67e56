"""The structure of the coordinates' gradient of a :class:`~casshell.continuation.contact.ContactSystem`
(where its local part ``Dl`` and its whole ``D = U Dl`` have their nonzeros, and how the
cell terms fill them: :func:`gradient_structure`), which depends on the shell and the
contact's points alone, kept per shell for the last sets of points (a trace rebuilds
its equations with the same points about every other time); D's values and the
stationarity's units of an evaluation, made when asked for (:func:`full_gradient`,
:func:`units_of`)."""
from __future__ import annotations

import weakref
from types import SimpleNamespace

import numpy as np
import scipy.sparse as sps

from .contactfactor import full_from_local, summation

__all__ = ["gradient_structure", "full_gradient", "units_of"]

_STRUCTURES: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_KEEP = 64  # the sets of points kept per shell


def gradient_structure(system) -> dict:
    """The structure's arrays of a ContactSystem (its ``base``, ``pnodes``, ``k``, ``N``
    and ``nf`` set) by attribute name: rt of a node is its unknown, zt of a node
    depends on every cell after it (psit at both ends, fs); the summation of those
    triplets into D's CSR nonzeros.  The arrays are shared by the systems of the same
    points on the same shell and never written to."""
    cache = _STRUCTURES.setdefault(system.base.kkt, {})
    key = system.pnodes.tobytes()
    hit = cache.get(key)
    if hit is None:
        hit = vars(_build(system))
        if len(cache) >= _KEEP:
            cache.pop(next(iter(cache)))
        cache[key] = hit
    return hit


def _build(system) -> SimpleNamespace:
    out = SimpleNamespace()
    k, N = system.k, system.N
    lay, K = system.base.disc.layout, system.base.kkt
    zmap = -np.ones(lay.nx, dtype=int)
    zmap[K.free_idx] = np.arange(system.nf)
    f = lay.fields
    n = system.base.disc.n
    P = system.pnodes
    jr = zmap[f["rt"].start + P]
    has = jr >= 0
    counts = n - P  # the cells after each node
    a_of = np.repeat(np.arange(len(P)), counts)
    ls = (np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
          + np.repeat(P, counts))
    xi = np.stack([f["psit"].start + ls, f["psit"].start + ls + 1, f["fs"].start + ls],
                  axis=1).ravel()  # (cell, component) in the order of the cells
    j = zmap[xi]
    keep = j >= 0
    rows = np.concatenate([2 * np.flatnonzero(has), np.repeat(2 * a_of + 1, 3)[keep]])
    cols = np.concatenate([jr[has], j[keep]])
    comp = np.concatenate([np.full(int(has.sum()), -1), np.tile(np.arange(3), len(ls))[keep]])
    cell = np.concatenate([np.zeros(int(has.sum()), int), np.repeat(ls, 3)[keep]])
    # D = U Dl: Dl holds of each zt row the cells up to the next point only (each
    # cell once) and U sums the zt rows of the points after (coordinate_products)
    nxt = np.append(P[1:], n) if len(P) else np.zeros(0, int)
    own = np.concatenate([np.ones(int(has.sum()), bool),
                          np.repeat(ls < np.repeat(nxt, counts), 3)[keep]])
    out._Dl_rows, out._Dl_cols = rows[own], cols[own]
    out._Dl_comp, out._Dl_cell = comp[own], cell[own]
    out._Dl_sign = np.where(out._Dl_comp < 0, 1.0, -1.0)
    # the flat positions in the (3, n) cell gradient of the entries of Dl (the rt
    # entries, a one, at 0)
    out._Dl_one = out._Dl_comp < 0
    out._Dl_flat = np.maximum(out._Dl_comp, 0) * n + out._Dl_cell
    out._inner = P < n
    out._p_inner = P[out._inner]
    out._Dl_inv, out._Dl_nnz, indptr, indices = summation(
        out._Dl_rows, out._Dl_cols, k, N)
    out._Dl_csr = (indptr, indices)
    out._border = [None]  # (its BorderPattern, made on first use: border_pattern)
    lrows = np.repeat(np.arange(k), np.diff(indptr))
    R = sps.csr_matrix((np.ones(len(lrows)), np.arange(len(lrows)), indptr),
                       shape=(k, len(lrows)))
    out._Dl_pattern = (lrows, indices, R, (k, N))
    # D's nonzeros (CSR order) as sums of Dl's: a slot of zt row a sums the Dl
    # entries of its column in the rows of the points from a on (two at most)
    _, _, out._D_indptr, out._D_indices = summation(rows, cols, k, N)
    out._D_rows = np.repeat(np.arange(k), np.diff(out._D_indptr))
    out._D_from = full_from_local(out._D_rows, out._D_indices, indptr, indices, k)
    return out


def full_gradient(system, Dl):
    """The nonzeros of a ContactSystem's D = U Dl (CSR order of its pattern) for the
    local part Dl of an evaluation, as a function of no arguments computed on its first
    call (the solves need Dl alone)."""
    made = []

    def data():
        if not made:
            pad = np.append(Dl.data, 0.0)
            out = pad[system._D_from[0]] if system._D_from else np.zeros(0)
            for f in system._D_from[1:]:
                out = out + pad[f]
            made.append(out)
        return made[0]
    return data


def units_of(system, Pb, Ddata, abs_pi: np.ndarray):
    """The units of a ContactSystem's :attr:`ContactPoint.units` (the shell's and the
    coordinates' terms D^T pi) as a function, called on first use (``Ddata``: D's
    nonzeros, or a function making them)."""
    def units():
        out = system.base.kkt.units(Pb)
        if system.k:
            D = Ddata() if callable(Ddata) else Ddata
            out = out + np.bincount(system._D_indices, np.abs(D) * abs_pi[system._D_rows],
                                    minlength=system.N)[:system.nf]
        return out
    return units
