"""Drive casshell's C kernels compiled with AddressSanitizer (run by
tests/test_kernels_asan.py in a subprocess with libasan preloaded).

Every ctypes kernel (linalg/banded.c, linalg/ldlt.c, linalg/border.c, geometry.c and the
row-by-row solve of continuation/contactfactor.py) is rebuilt with ``-fsanitize=address`` through
casshell.jit (the flags are part of a library's key: a separate cache entry) and called
through casshell's own wrappers on small and edge-case sizes, its results checked
against dense numpy.  An out-of-bounds read or write of any kernel aborts the process
with an AddressSanitizer report; the script prints "kernels ok" at the end otherwise.
"""
from __future__ import annotations

import sys
import types

import numpy as np
import scipy.sparse as sps

from casshell import geometry, jit
from casshell.continuation import contactfactor
from casshell.linalg import banded, border, ldlt

ASAN = ("-fsanitize=address", "-fno-omit-frame-pointer", "-g")


def _sanitized(name, code, signatures, flags=jit.FLAGS):
    lib = jit.c_library(name, code, signatures, tuple(flags) + ASAN)
    if lib is None:
        sys.exit(f"could not build {name} with AddressSanitizer")
    return lib


for module in (banded, ldlt, border, geometry, contactfactor):
    module.c_library = _sanitized
for cached in (banded._library, ldlt._library, border._library, geometry._library,
               contactfactor._many_library):
    cached.cache_clear()


def banded_matrix(rng, n, kl, symmetric=False):
    A = np.zeros((n, n))
    for d in range(-kl, kl + 1):
        A += np.diag(rng.standard_normal(n - abs(d)), d)
    A += 4 * kl * np.eye(n) * rng.choice([-1.0, 1.0], n)  # nonsingular, indefinite
    return 0.5 * (A + A.T) if symmetric else A


def check_banded(rng, n, kl):
    A = sps.csc_matrix(banded_matrix(rng, n, kl))
    A.sort_indices()
    layout = banded.BandLayout(A.indices, A.indptr, np.arange(n), n)
    lu = layout.factor(A.data)
    for b in (rng.standard_normal(n), rng.standard_normal((n, 3))):
        assert np.allclose(A @ lu.solve(b), b, atol=1e-8), (n, kl)
    B = rng.standard_normal((n, 4))  # the row-by-row solve of the contact border
    X = contactfactor.solve_many(types.SimpleNamespace(lu=lu, solve=lu.solve), B)
    assert np.allclose(A @ X, B, atol=1e-8), (n, kl)
    S = sps.csc_matrix(banded_matrix(rng, n, kl, symmetric=True))
    S.sort_indices()
    sym = banded.BandLayout(S.indices, S.indptr, np.arange(n), n)
    neg = sym.negative_pivots(S.data)
    assert neg in (-1, int(np.sum(np.linalg.eigvalsh(S.toarray()) < 0))), (n, kl)
    C = sps.csr_matrix(rng.standard_normal((3, n)) * (rng.random((3, n)) < 0.3))
    C.sort_indices()  # the border's Schur complement of the symmetric S (border.c)
    T = border.border_schur(sym.factor(S.data), border.BorderPattern(C.indptr, C.indices, sym.pos),
                            C.data)
    assert np.allclose(T, C @ np.linalg.solve(S.toarray(), C.toarray().T), atol=1e-8), (n, kl)
    x = rng.standard_normal(n)
    J = sps.csc_matrix(A)
    J.indices = J.indices.astype(np.intc)
    y, s = banded.apply_abs(J, x)
    assert np.allclose(y, A @ x) and np.allclose(s, abs(A) @ abs(x)), (n, kl)


def check_ldlt(rng, n, kl):
    S = sps.csc_matrix(banded_matrix(rng, n, kl, symmetric=True))
    S.sort_indices()
    band = ldlt.SymmetricBand(S.indices, S.indptr, rng.permutation(n), n)
    try:
        fac = band.factor(S.data)
    except ldlt.SmallPivot:
        return
    assert fac.negative == int(np.sum(np.linalg.eigvalsh(S.toarray()) < 0)), (n, kl)
    for b in (rng.standard_normal(n), rng.standard_normal((n, 2))):
        assert np.allclose(S @ fac.solve(b), b, atol=1e-8), (n, kl)


def check_geometry(rng, m):
    s = np.linspace(0.0, 2.5 * np.pi, m)
    x = np.abs(np.sin(s)) + 0.01 * rng.standard_normal(m)
    z = -np.cos(s) + 0.01 * rng.standard_normal(m)
    h = np.full(m, 0.05) + 0.01 * rng.random(m)
    for ends in ((True, True), (False, True), (False, False)):
        a = geometry.contact_check(x, z, h, ends)
        b = geometry._contact_check_numpy(x, z, h, ends)
        assert a["self_intersects"] == b["self_intersects"], m
        assert a["min_gap"] == b["min_gap"] or abs(a["min_gap"] - b["min_gap"]) < 1e-12, m
    p = np.column_stack([x, z])
    assert geometry._segments_cross(p) == geometry._segments_cross_bruteforce(p), m
    if m:
        A = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(z)))])
        geometry._min_far_gap(p, A, h)


def main():
    rng = np.random.default_rng(0)
    assert banded.compiled_available() and ldlt.available()
    for n in (1, 2, 3, 5, 6, 17, 40):
        for kl in (0, 1, 2, 5):
            if kl < n:
                check_banded(rng, n, kl)
                check_ldlt(rng, n, kl)
    for n, kl in ((9, 8), (16, 7), (17, 8), (23, 9), (40, 16), (40, 39)):  # (ldlt's panels of 8)
        check_ldlt(rng, n, kl)
    for m in (1, 2, 3, 4, 15, 16, 17, 31, 32, 33, 100, 257):
        check_geometry(rng, m)
    print("kernels ok")


if __name__ == "__main__":
    main()
