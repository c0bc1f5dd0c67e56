"""The 3D incompressible neo-Hookean body: the spherically symmetric solution by
quadrature, a compatible geometry at zero energy, mesh convergence in both directions,
the KKT matrix and its inertia, and the comparison with the shell theories."""
import dataclasses
import json
import math

import numpy as np
import pytest

import casshell
from casshell.errors import InputError
from casshell.problem.scenes.sphere import sphere, sphere_exact
from casshell.solid import solve3d, sphere_reference, trace3d
from casshell.solid.solve import equilibrium, shell_start
from casshell.solid.system import SolidSystem, deformation_gradient


def _sphere_state(f, k0, ns, nz, t=0.15, pressure="P1disc"):
    sy = SolidSystem(sphere, np.linspace(0, math.pi, ns + 1), nz, pressure=pressure)
    sy.set_params(sphere.resolve({"t": t, "f": f, "k0": k0}))
    ref = sphere_reference(t, f, k0)
    s = np.linspace(0, math.pi, 401)
    rm = ref["rho_mid"]
    return equilibrium(sy, shell_start(sy, s, rm * np.sin(s), -rm * np.cos(s) + 1 - rm, s)), ref


def test_the_reference_sphere_tends_to_the_shell_energy_as_the_shell_thins():
    """The quadrature solution against the classical shell's exact sphere: the relative
    difference of the energies falls like t^2 (measured 8.6e-3, 2.2e-3, 5.4e-4)."""
    rel = [sphere_reference(t, 1.0, 2.0)["energy"] / sphere_exact("classical", t, 1.0, 2.0)["energy"] - 1
           for t in (0.15, 0.075, 0.0375)]
    assert abs(rel[0]) < 2e-2
    for a, b in zip(rel, rel[1:]):
        assert 3.5 < a / b < 4.5, rel


def test_a_compatible_geometry_has_zero_strain_pointwise_and_zero_energy_in_the_limit():
    """f = 0.9, k0 = 1/f: the intrinsic body is a sphere of radius f.  The exact map
    R = (f - zeta0) sin s, Z = -(f - zeta0) cos s has I1 = 3 and det F = 1 to rounding;
    the discrete energy falls to zero at order 4 along s (measured 1.5e-6, 1.1e-7,
    7.4e-9 at ns = 16, 32, 64), as does the error of d (7.6e-5, 5.8e-6, 4.8e-7)."""
    f = 0.9
    k0 = 1 / f
    for s, z0 in ((0.3, -0.05), (1.7, 0.08), (3.0, 0.0)):
        rho = f - z0
        A = f * (1 - k0 * z0)
        B = f * math.sin(s) * (1 - k0 * z0)
        I1, J = deformation_gradient(rho * math.cos(s), rho * math.sin(s), -math.sin(s),
                                     math.cos(s), rho * math.sin(s), A, B)
        assert abs(I1 - 3) < 1e-14 and abs(J - 1) < 1e-14
    e, dd = [], []
    for ns in (16, 32, 64):
        st, ref = _sphere_state(f, k0, ns, 2)
        assert ref["energy"] < 1e-15
        e.append(st.energy)
        dd.append(abs(st.d - ref["d"]))
    assert e[2] < 1e-8 and all(a / b > 12 for a, b in zip(e, e[1:])), e
    assert dd[2] < 1e-6 and all(a / b > 10 for a, b in zip(dd, dd[1:])), dd


def test_the_sphere_converges_to_the_quadrature_solution_in_both_directions():
    """f = 0.9, k0 = 1 (incompatible): energy and d against sphere_reference, along s
    (nz = 6) and across (ns = 256 would be exact to 1e-9; ns = 128 here): observed
    orders near 4 (measured 4.0, 5.5 along; 4.0, 4.0 across)."""
    along = [abs(_sphere_state(0.9, 1.0, ns, 6)[0].energy - sphere_reference(0.15, 0.9, 1.0)["energy"])
             for ns in (16, 32, 64)]
    assert along[0] / along[1] > 10 and along[1] / along[2] > 10, along
    across = []
    for nz in (1, 2):
        st, ref = _sphere_state(0.9, 1.0, 128, nz)
        across.append(abs(st.energy - ref["energy"]))
        assert st.n_negative == 0
    assert across[0] / across[1] > 10, across
    assert across[1] < 1e-4 * ref["energy"]
    st, ref = _sphere_state(0.9, 1.0, 128, 4)
    assert abs(st.d - ref["d"]) < 2e-6 and abs(st.energy - ref["energy"]) < 2e-5 * ref["energy"]


def test_the_kkt_matrix_is_the_derivative_of_the_residual():
    st, _ = _sphere_state(0.9, 1.0, 8, 1)
    sy = st.system
    rng = np.random.default_rng(1)
    w = st.w + 1e-3 * rng.standard_normal(st.w.size)
    _, G, K, _ = sy.evaluate(w, st.xfix)
    v = rng.standard_normal(st.w.size)
    eps = 1e-6
    Gp = sy.evaluate(w + eps * v, st.xfix)[1]
    Gm = sy.evaluate(w - eps * v, st.xfix)[1]
    fd = (Gp - Gm) / (2 * eps)
    assert np.max(np.abs(fd - K @ v)) < 1e-6 * np.max(np.abs(K @ v))
    assert abs(K - K.T).max() < 1e-12


@pytest.mark.parametrize("pressure", ["P1disc", "Q1"])
def test_the_banded_inertia_is_the_dense_one(pressure):
    """Strongly incompatible spheres (k0 = -2, -4) on 64 x 2 elements, where both
    mixed elements have (spurious, mesh-scale) negative eigenvalues, and a stable
    sphere: the banded LDL^T's count equals the dense eigenvalues'."""
    counts = []
    for k0 in (1.0, -2.0, -4.0):
        st, _ = _sphere_state(1.0 if k0 < 0 else 0.9, k0, 64, 2, pressure=pressure)
        _, _, K, _ = st.system.evaluate(st.w, st.xfix)
        dense = int(np.sum(np.linalg.eigvalsh(K.toarray()) < 0)) - st.system.m
        assert st.n_negative == dense
        counts.append(dense)
    assert counts[0] == 0 and max(counts) > 0, counts


def test_trace3d_stops_at_the_constriction_limit_and_refuses_bad_steps():
    tr = trace3d("volvox", "large-bending", "k", 8.0, 9.0, 0.5, n=32, params={"w": 0.2}, nz=2)
    assert [p["value"] for p in tr.points] == [8.0, 8.5] and "constriction" in tr.stopped
    tr = trace3d("volvox", "large-bending", "k", 1.0, 2.0, 0.6, n=32, params={"w": 0.2}, nz=2)
    assert [p["value"] for p in tr.points] == pytest.approx([1.0, 1.6, 2.0])
    for bad in ({"tol": 0.0}, {"step": -1.0}, {"stop": math.inf}):
        with pytest.raises(InputError):
            trace3d("volvox", "large-bending", "k", 1.0, **{"stop": 2.0, **bad})


def test_solve3d_on_volvox_is_close_to_the_shell_theories_with_error_bars(tmp_path):
    r = solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=64, nz=2)
    assert r.stable and len(r.levels) == 3
    assert 0 < r.error["d"] < 1e-3 and 0 < r.error["energy"] < 1e-4
    lb = casshell.solve("volvox", "large-bending", n=200,
                        params={"k": 2.0, "w": 0.2}, error_estimate=False)
    assert abs(r.d - lb.d) < 6e-3 and abs(r.energy - lb.energy) < 3e-3 * r.energy
    s, R, Z = (r.midline[k] for k in ("s", "R", "Z"))
    assert R[0] == 0 and R[-1] == 0 and abs(Z[-1] - 1.0) < 1e-14  # anterior pole held
    other = solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=64, nz=2, faces="undeformed")
    assert 2e-4 < abs(other.d - r.d) < 2e-3  # a different body (measured 5.6e-4 at 256 x 8)
    back = json.loads(r.save(tmp_path / "r.json").read_text())
    assert back["d"] == r.d and back["stable"] and len(back["section"]["R"]) == 129


def test_trace3d_locates_the_onset_and_the_creasing_stretch(tmp_path):
    """w = 0.5 on 128 x 4 elements: the discrete onset at k = 4.19 (a mesh-scale mode
    on the inner face of the anterior fold), the creasing stretch reached at k = 3.97
    at the contraction step's inner face."""
    tr = trace3d("volvox", "large-bending", "k", 3.5, 4.5, 0.5, n=128, params={"w": 0.5}, nz=4,
                 tol=1e-2)
    assert [p["value"] for p in tr.points] == [3.5, 4.0, 4.5]
    neg = [p["n_negative"] for p in tr.points]
    assert neg[0] == 0 and neg[-1] > 0
    o = tr.onset
    assert o is not None and o["bracket"][1] - o["bracket"][0] <= 1e-2
    assert o["mode"]["eigenvalue"] < 0 and 4.0 < o["value"] < 4.5 and o["located"]
    assert o["mode"]["xi"] == 0.5 and 1.5 < o["mode"]["s"] < 1.7  # inner face, anterior fold
    c = tr.crease
    stretches = [p["face_stretch"] for p in tr.points]
    assert all(a > b for a, b in zip(stretches, stretches[1:]))  # compression grows with k
    assert c is not None and 3.5 < c["value"] < 4.0 and c["face"] == "inner"
    assert 1.5 < c["face_s"] < 1.55 and not c.get("at_start")  # just past s0 = sf = 1.5
    e = tr.error  # the onset's error bar: half its bisection bracket
    assert e.method == "bisection" and e.value == 0.5 * (o["bracket"][1] - o["bracket"][0])
    back = casshell.load(tr.save(tmp_path / "tr.json"))
    assert back == tr and back.onset["mode"]["s"] == o["mode"]["s"] and back.error == e


def test_bad_input_is_refused():
    with pytest.raises(InputError, match="ns"):
        solve3d("volvox", n=7)
    with pytest.raises(InputError, match="nz"):
        solve3d("volvox", nz=3)
    with pytest.raises(InputError, match="pressure"):
        solve3d("volvox", pressure="P0")
    with pytest.raises(InputError, match="faces"):
        solve3d("volvox", faces="middle")
    with pytest.raises(casshell.errors.ConstrictionError):
        solve3d("volvox", params={"k": 9.0, "w": 0.5})
    with pytest.raises(InputError, match="stop"):
        trace3d("volvox", "large-bending", "k", 2.0, 1.0)
    with pytest.raises(InputError, match="mapping"):
        solve3d("volvox", [("k", 2.0)])
    with pytest.raises(InputError, match="guess"):
        solve3d("volvox", params={"k": 2.0}, n=32, nz=2, guess={"d": 0.2})
    with pytest.raises(InputError, match="constricted"):
        sphere_reference(0.15, 1.0, 20.0)
    with pytest.raises(InputError):
        sphere_reference(0.15, -1.0, 1.0)


def test_the_cli_prints_json(capsys):
    from casshell.app.cli import main

    assert main(["solve3d", "volvox", "--set", "k=2", "--ns", "32", "--nz", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) >= {"d", "energy", "error", "stable", "mesh"}
    assert out["mesh"] == {"ns": 32, "nz": 2, "faces": "intrinsic", "pressure": "P1disc"}


@pytest.mark.slow
def test_both_shell_theories_tend_to_3d_as_the_shell_thins_at_small_strain():
    """fp = 0.97, k = 1.5, w = 0.2 (elastic strains below 5 %): as t halves from 0.15
    to 0.0375 the shell theories' errors in d and E fall (measured: classical d
    1.5e-4, 7.0e-5, 3.4e-5 and E 1.5e-2, 4.6e-3, 8.9e-4; large-bending d 1.1e-3,
    2.8e-4, 7.3e-5 and E 1.2e-2, 4.3e-3, 9.1e-4)."""
    from casshell.solid import compare_shells

    errs = {m: {"d": [], "E": []} for m in ("classical", "large-bending")}
    for t in (0.15, 0.075, 0.0375):
        r = solve3d("volvox", params={"k": 1.5, "w": 0.2, "t": t, "fp": 0.97})
        c = compare_shells(r)
        for m in errs:
            errs[m]["d"].append(abs(c[m]["d_minus_3d"]))
            errs[m]["E"].append(abs(c[m]["energy_minus_3d"]) / r.energy)
    for m, e in errs.items():
        for q, v in e.items():
            assert v[0] / v[1] > 1.8 and v[1] / v[2] > 1.8, (m, q, v)


def test_mesh_sizes_and_trace_lengths_are_bounded_up_front():
    """Meshes whose estimated memory exceeds the limit and traces of too many values are
    refused before anything is built, with the limit in the message; the CLI exits 2."""
    from casshell.app.cli import main
    from casshell.solid.api import MAX_MESH_GB, MAX_TRACE_POINTS, mesh_memory

    assert mesh_memory(256, 8) < 0.2e9 < mesh_memory(1024, 8) < 1e9  # measured 0.13, 0.46 GB
    for ns, nz in ((256, 10000), (100000, 8), (1000000000, 8)):
        assert mesh_memory(ns, nz) > MAX_MESH_GB * 1e9
        with pytest.raises(InputError, match=f"limit is {MAX_MESH_GB:g} GB"):
            solve3d("volvox", params={"k": 2.0}, n=ns, nz=nz)
        assert main(["solve3d", "volvox", "--ns", str(ns), "--nz", str(nz)]) == 2
    with pytest.raises(InputError, match=f"at most {MAX_TRACE_POINTS}"):
        trace3d("volvox", "large-bending", "k", 2.0, 1e6, 1e-6)
    assert main(["solve3d", "volvox", "--trace", "2", "1e6", "1e-6"]) == 2


def test_a_saved_result_loads_back_equal(tmp_path, monkeypatch):
    from casshell.results import to_json
    from casshell.solid import Solid3D

    r = solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2)
    path = r.save(tmp_path / "r.json")
    back = Solid3D.load(path)
    assert to_json(back.to_dict()) == to_json(r.to_dict())
    assert back.scene is r.scene and back.params == r.params
    for k in ("s", "xi", "R", "Z"):
        assert np.array_equal(back.section[k], r.section[k])
    data = json.loads(path.read_text())
    assert data["format"] == "casshell.solid3d" and data["version"] == 2
    # a version 1 file (before the result base: no model, n or options; its error bars
    # plain pairs of d and energy) loads with the same numbers
    v1 = {k: v for k, v in data.items() if k not in ("model", "n", "options")}
    v1.update(version=1, error={"d": r.error.d, "energy": r.error.energy},
              error_parts={k: {"d": e.d, "energy": e.energy} for k, e in r.error_parts.items()})
    old = tmp_path / "v1.json"
    old.write_text(json.dumps(v1))
    back = casshell.load(old)
    assert back == dataclasses.replace(r, options={})
    assert back.error.method == "halving" and back.error_parts["along"].d == r.error_parts["along"].d
    old.unlink()
    assert not [p for p in tmp_path.iterdir() if p.name != "r.json"]  # no temporary left
    bad = tmp_path / "bad.json"
    bad.write_text(path.read_text()[:1000])  # truncated
    with pytest.raises(InputError, match="truncated"):
        Solid3D.load(bad)
    bad.write_text(json.dumps({**data, "version": 99}))
    with pytest.raises(InputError, match="version"):
        Solid3D.load(bad)
    # a disk filling up during the write leaves the old file whole and no temporary
    from pathlib import Path

    real = Path.write_bytes

    def full(self, data):
        real(self, data[:len(data) // 2])
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(Path, "write_bytes", full)
    with pytest.raises(InputError, match="No space left"):
        r.save(path)
    monkeypatch.undo()
    bad.unlink()
    assert to_json(Solid3D.load(path).to_dict()) == to_json(r.to_dict())
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]


def test_trace3d_rounds_the_fold_where_the_smooth_states_end():
    """w = 0.7 on 64 x 2 elements: the smooth lower branch ends at a fold (k = 3.977
    on this mesh), where the inner face at the step folds ever more sharply; the
    arclength continuation rounds it and comes back on an unstable branch with a
    more compressed face.  At k = 3.75 the trace has a state on each branch: two
    distinct equilibria whose inertias differ by one, as at a saddle-node."""
    tr = trace3d("volvox", "large-bending", "k", 3.5, 4.5, 0.25, n=64, params={"w": 0.7}, nz=2,
                 max_folds=1)
    assert len(tr.folds) == 1 and "fold" in tr.stopped
    f = tr.folds[0]
    assert 3.75 < f["value"] < 4.0
    signs = [p["dvalue"] > 0 for p in tr.path if p["dvalue"] is not None]
    assert signs[0] and not signs[-1] and signs.count(True) + signs.count(False) == len(signs)
    assert max(p["value"] for p in tr.path) == pytest.approx(f["value"], abs=1e-6)
    at = [p for p in tr.points if p["value"] == 3.75]
    assert len(at) == 2
    lower, upper = at
    assert upper["n_negative"] == lower["n_negative"] + 1
    assert upper["smallest_stretch"] < f["smallest_stretch"] < lower["smallest_stretch"]
    assert abs(upper["d"] - lower["d"]) > 1e-3 and upper["energy"] > lower["energy"]
    o = tr.onset  # the inertia changes at the fold itself
    assert o["at_fold"] and o["value"] == f["value"] and o["d"] == f["d"]


def test_the_banded_ldlt_against_dense_linear_algebra():
    """casshell.linalg.ldlt on seeded random symmetric indefinite banded matrices and a
    KKT matrix: the negative pivots are the negative eigenvalues, the solve is
    np.linalg.solve's; a multiplier ordered before what it constrains gives a zero
    pivot (SmallPivot), where the dense Bunch-Kaufman count still decides."""
    import scipy.sparse as sps

    from casshell.linalg.ldlt import SmallPivot, SymmetricBand, dense_negative

    rng = np.random.default_rng(3)
    n, kl = 300, 7
    A = np.zeros((n, n))
    for k in range(kl + 1):
        v = rng.standard_normal(n - k)
        A += np.diag(v, -k) + (np.diag(v, k) if k else 0)
    A += np.diag(rng.uniform(-4, 4, n))
    perm = rng.permutation(n)  # stored in a scrambled order, banded in keys
    Ap = A[np.ix_(perm, perm)]
    keys = perm.astype(float)  # unknown i of Ap is unknown perm[i] of A
    S = sps.csc_matrix(Ap)
    S.sort_indices()
    band = SymmetricBand(S.indices, S.indptr, keys, n)
    assert band.kl == kl
    f = band.factor(S.data)
    assert f.negative == int(np.sum(np.linalg.eigvalsh(A) < 0)) == dense_negative(Ap)
    b = rng.standard_normal((n, 2))
    assert np.allclose(f.solve(b), np.linalg.solve(Ap, b), rtol=1e-9, atol=1e-9)
    # a KKT matrix: H positive definite (tridiagonal), one constraint on unknowns 0, 1
    H = np.diag(np.full(6, 2.0)) - np.diag(np.ones(5), 1) - np.diag(np.ones(5), -1)
    K = np.zeros((7, 7))
    K[:6, :6] = H
    K[6, :2] = K[:2, 6] = 1.0
    K[6, 6] = 1.0  # (the multiplier's zero diagonal stored: set to zero below)
    Ks = sps.csc_matrix(K)
    Ks.data[(Ks.indices == 6) & (np.repeat(np.arange(7), np.diff(Ks.indptr)) == 6)] = 0.0
    K[6, 6] = 0.0
    Ks.sort_indices()
    ok = SymmetricBand(Ks.indices, Ks.indptr, np.array([0, 1, 3, 4, 5, 6, 2.0]), 7)
    assert ok.factor(Ks.data).negative == 1  # Gould: neig - m = 0 (a minimum)
    bad = SymmetricBand(Ks.indices, Ks.indptr, np.array([1, 2, 3, 4, 5, 6, 0.0]), 7)
    with pytest.raises(SmallPivot):
        bad.factor(Ks.data)
    assert bad.negative(Ks.data) == -1 and dense_negative(K) == 1


def test_the_most_negative_mode_is_the_dense_one(monkeypatch):
    """The onset's mode (:func:`most_negative_mode`: the eigenvalue bracketed by
    inertias of the shifted KKT matrix, then shift-invert Lanczos) against the dense
    generalized eigenproblem of the reduced Hessian in the nodal-mass metric on a small
    mesh; a stable state has none; ``past_fold=0`` ends a trace at its fold."""
    import scipy.linalg as sla

    from casshell.solid import trace as trace_module
    from casshell.solid.solve import most_negative_mode, nodal_mass

    seen = []
    peak = trace_module._mode_peak

    def keep(st):
        seen.append(st)
        return peak(st)

    monkeypatch.setattr(trace_module, "_mode_peak", keep)
    tr = trace3d("volvox", "large-bending", "k", 3.0, 3.5, 0.5, n=32, params={"w": 0.5}, nz=4,
                 tol=5e-2)
    assert tr.onset is not None and len(seen) == 1  # (seen: the bracket's unstable end)
    st = seen[0]
    sy = st.system
    _, _, K, _ = sy.evaluate(st.w, st.xfix)
    K = K.toarray()
    nf = sy.n_free
    Z = sla.null_space(K[nf:, :nf])  # the constraints' null space
    M = np.diag(nodal_mass(sy))
    ev = sla.eigh(Z.T @ K[:nf, :nf] @ Z, Z.T @ M @ Z, eigvals_only=True)
    assert ev[0] < 0 and np.sum(ev < 0) == st.n_negative
    lam, V = most_negative_mode(st)
    assert lam[0] == pytest.approx(ev[0], rel=1e-8)
    assert tr.onset["mode"]["eigenvalue"] == pytest.approx(ev[0], rel=1e-8)
    assert most_negative_mode(_sphere_state(1.1, 0.0, 16, 2)[0]) is None  # a stable sphere
    f = trace3d("volvox", "large-bending", "k", 3.5, 4.5, 0.25, n=64, params={"w": 0.7}, nz=2,
                max_folds=1,
                past_fold=0.0)
    assert len(f.folds) == 1 and "fold" in f.stopped
    assert max(p["value"] for p in f.path) == pytest.approx(f.folds[0]["value"], abs=1e-6)
    assert len([p for p in f.points if p["value"] == 3.75]) == 1  # not back on the upper
    #                                                                branch (default: it is)


@pytest.mark.parametrize("nz", [2, 4])
def test_a_transfer_is_the_tensor_product_cubic_interpolant(monkeypatch, nz):
    """State3D.transfer (one not-a-knot cubic spline along s, then one across) gives
    the positions of scipy's tensor-product cubic (RegularGridInterpolator, its spline
    coefficients by a direct solve) on the real states of a solve3d, the linear
    interpolant from a mesh of fewer than four nodes across (nz = 1)."""
    import scipy.sparse.linalg as ssl
    from scipy.interpolate import RegularGridInterpolator

    from casshell.solid.solve import State3D

    transfer, seen = State3D.transfer, []

    def check(self, other):
        x, c = transfer(self, other)
        sy, want = self.system, np.empty_like(x)
        pts = np.stack(np.meshgrid(other.s, other.xi, indexing="ij"), -1).reshape(-1, 2)
        kw = {"method": "cubic", "solver": ssl.spsolve} if sy.nJ >= 4 else {"method": "linear"}
        for comp, F in zip((0, 1), self.grid()):
            f = RegularGridInterpolator((sy.s, sy.xi), F, **kw)
            want[comp::2] = f(pts).reshape(other.nI, other.nJ).T.ravel()
        want[0::2].reshape(other.nJ, other.nI)[:, [0, -1]] = 0.0
        seen.append((kw["method"], float(np.max(np.abs(x - want)) / np.max(np.abs(want)))))
        return x, c

    monkeypatch.setattr(State3D, "transfer", check)
    solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=nz, progress=False)
    assert len(seen) == 2 and ("cubic" in dict(seen)) and (("linear" in dict(seen)) == (nz == 2))
    assert max(err for _, err in seen) < 1e-12, seen
