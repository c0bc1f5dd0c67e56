"""Non-axisymmetric stability (modes m): rigid motions, the symmetry of the sphere and
the axisymmetric inertia as checks that need no closed form."""
import numpy as np
import pytest

import casshell
from casshell.errors import InputError
from casshell.azimuthal.modes import stability


@pytest.fixture(scope="module")
def spheres():
    """The stress-free uniform sphere (f = 1, k0 = 1), modes 0 ... 4, on two meshes."""
    out = {}
    for n in (100, 200):
        sol = casshell.solve("sphere", "classical", n=n,
                             params={"f": 1.0, "k0": 1.0}, error_estimate=False)
        out[n] = stability(sol, modes=4, eigenvalues=10)
    return out


def _full_spectrum(st, m, k):
    """The k smallest eigenvalues of mode m's whole pencil (rigid motions not removed),
    by shift-invert Lanczos just below zero."""
    import scipy.sparse as sps
    import scipy.sparse.linalg as spla

    ms = st.system
    H, _ = ms.assemble(m)
    T = ms.reduction(m)
    Hr = (T.T @ H @ T).tocsc()
    Mr = (T.T @ sps.diags(ms.mass(m)) @ T).tocsc()
    lam = spla.eigsh(0.5 * (Hr + Hr.T), k, Mr, sigma=-1e-3, which="LM", return_eigenvectors=False)
    return np.sort(lam)


def test_the_stress_free_sphere_is_stable_with_its_rigid_motions_at_zero(spheres):
    for st in spheres.values():
        assert st.stable and st.critical_m is None
        for sp in st.modes:
            assert sp.n_negative == 0
            assert sp.eigenvalues[0] > 0.1 and sp.smallest_elastic == sp.eigenvalues[0]
            rigid = {0: 2, 1: 2}.get(sp.m, 0)  # translation and rotation (m = 0, 1)
            assert len(sp.rigid) == len(sp.rigid_assembled) == rigid
            assert all(abs(v) < 1e-12 * sp.smallest_elastic for v in sp.rigid.values())
            assert all(abs(v) < 1e-8 * sp.smallest_elastic for v in sp.rigid_assembled.values())


def test_the_rigid_motions_are_the_only_zero_eigenvalues_of_the_whole_pencil(spheres):
    """Without removing them: the rigid motions are the first eigenvalues (zero to
    1e-8 of the smallest elastic one), then come the complement's eigenvalues."""
    st = spheres[100]
    for sp in st.modes[:3]:
        nr = len(sp.rigid)
        lam = _full_spectrum(st, sp.m, nr + 4)
        assert np.all(np.abs(lam[:nr]) < 1e-8 * sp.smallest_elastic), lam
        assert np.allclose(lam[nr:], sp.eigenvalues[:4], rtol=1e-7), (lam, sp.eigenvalues)


def test_each_block_of_the_sphere_contains_the_next_one_at_second_order(spheres):
    """Each spherical-harmonic degree l appears in every block m <= l: the spectrum of
    block m + 1 lies in that of block m (m >= 1), to a discretisation error that falls
    with n: the largest discrepancy of the first four eigenvalues of blocks 2 ... 4 is
    7.4e-4, 2.6e-4 and 8.6e-5 at n = 100, 200, 400 (order 1.5 to 1.6, single pairs 1.4
    to 2.0)."""
    worst = {}
    for n, st in spheres.items():
        err = 0.0
        for lo, hi in zip(st.modes[1:], st.modes[2:]):
            lam_lo = lo.eigenvalues[lo.eigenvalues > 1e-6]
            for lam in hi.eigenvalues[:4]:
                if lam < lam_lo[-1]:
                    err = max(err, float(np.min(np.abs(lam_lo - lam)) / lam))
        worst[n] = err
    assert worst[200] < 2e-3, worst
    assert worst[100] / worst[200] > 2.5, worst  # (measured 2.99)


@pytest.mark.parametrize("model", ["classical", "large-bending"])
def test_the_general_densities_reduce_to_the_axisymmetric_ones(model):
    """For axisymmetric shapes (diagonal fundamental forms) the general densities are
    casshell's: eq:edens2, and eq:edensk up to |eta| = 0.9995 (the thickness integral by
    quadrature against the closed-form moduli)."""
    import casadi as ca

    md = casshell.get_model(model)
    rng = np.random.default_rng(3)
    for eta in (0.0, 1e-3, 0.2, -0.299, 0.3, 0.6, -0.95, 0.99, 0.999, -0.9995):
        f0s, f0p = rng.uniform(0.7, 1.2, 2)
        r, t = rng.uniform(0.2, 1.0), 0.15
        k0s, k0p = 2 * eta * f0s * f0p / t, rng.uniform(-1, 2)
        fs, fp = f0s * (1 + rng.uniform(-0.05, 0.05)), f0p * (1 + rng.uniform(-0.05, 0.05))
        ks, kp = k0s + rng.uniform(-3, 3), k0p + rng.uniform(-1, 1)
        a = ca.DM(np.diag([fs**2, (fp * r) ** 2]))
        b = ca.DM(np.diag([fs**2 * ks, (fp * r) ** 2 * kp]))
        es, ephi = (fs - f0s) / f0s, (fp - f0p) / f0p
        Ks = (fs * ks - f0s * k0s) / (f0s**2 * f0p)
        Kp = (fp * kp - f0p * k0p) / (f0s * f0p**2)
        ref = float(md.density(es, ephi, Ks, Kp, t, eta))
        got = float(ca.evalf(md.general_density(a, b, f0s, f0p, k0s, k0p, r, t)))
        assert abs(got - ref) < 2e-12 * abs(ref), (eta, got, ref)


@pytest.mark.parametrize("model", ["classical", "large-bending"])
def test_mode_zero_has_the_axisymmetric_inertia_along_the_volvox_s_curve(model):
    """w = 0.8 (n = 200): at points on all three parts of the S-curve, the
    number of negative eigenvalues of mode 0 is the axisymmetric inertia of the trace.
    The rigid motions' quotients of the discrete energy are zero to at most 2.6e-12 of
    the smallest elastic eigenvalue (measured; that eigenvalue goes to zero at the
    folds); those of the assembled Hessian only to its rounding, eps |H| with |H| ~ 1e7
    at the bend region's finest cells (up to 6e-7 relative).  The complement's spectrum
    is that of the whole pencil past its rigid motions."""
    br = casshell.trace("volvox", model, "k", 0.0, 8.0, n=200, params={"w": 0.8}, levels=1,
                        contact=False, progress=False)
    picks = [i for i, p in enumerate(br.points) if 3.0 < p.value < 7.5][::5]
    assert {br.points[i].n_negative for i in picks} == {0, 1}
    for i in picks:
        st = stability(br, modes=2, index=i, eigenvalues=4)
        m0 = st.modes[0]
        assert m0.n_negative == br.points[i].n_negative, (i, br.points[i].value)
        for sp in st.modes[:2]:
            assert all(abs(v) < 1e-10 * abs(sp.smallest_elastic) for v in sp.rigid.values()), \
                (sp.rigid, sp.smallest_elastic)
        if i == picks[0]:
            for sp in st.modes[:2]:
                lam = _full_spectrum(st, sp.m, 6)
                assert np.allclose(lam[2:], sp.eigenvalues[:4], rtol=1e-6), (lam, sp.eigenvalues)
        assert abs(st.energy - br.points[i].energy_mesh) < 2e-2 * st.energy


def test_few_eigenvalues_do_not_count_the_rigid_motions_as_unstable(spheres):
    sol = casshell.solve("sphere", "classical", n=100,
                         params={"f": 1.0, "k0": 1.0}, error_estimate=False)
    for k in (1, 2):
        st = stability(sol, modes=2, eigenvalues=k)
        assert st.stable and all(len(sp.eigenvalues) == k for sp in st.modes)


def test_the_first_instability_is_interpolated_only_across_a_sign_change():
    from casshell.azimuthal.modes import _first_unstable

    rows = [{"index": 0, "value": 1.0, "d": 0.0, "n_negative": 1, "lowest": {1: -0.5},
             "negative": {1: 1}},
            {"index": 1, "value": 2.0, "d": 1.0, "n_negative": 0, "lowest": {1: -0.25},
             "negative": {1: 1}}]
    f = _first_unstable(rows, [0, 1], lambda r: r["n_negative"] == 0)
    assert f["index"] == 1 and "value" not in f  # both negative: no crossing between them
    rows[0].update(lowest={1: 0.25}, negative={1: 0})
    f = _first_unstable(rows, [0, 1], lambda r: True)
    assert f["index"] == 1 and abs(f["value"] - 1.5) < 1e-12 and abs(f["d"] - 0.5) < 1e-12


def test_stability_refuses_what_it_does_not_cover():
    from casshell.azimuthal.modes import stability_along

    with pytest.raises(InputError, match="Branch"):
        stability_along("volvox")
    with pytest.raises(InputError, match="an equilibrium is .* not 'nothing.json' .no such file"):
        stability("nothing.json")
    sol = casshell.solve("sphere", "classical", n=100, error_estimate=False)
    with pytest.raises(InputError, match="modes"):
        stability(sol, modes=[-1])
    with pytest.raises(InputError, match="modes"):
        stability(sol, modes=[0.5])
    for bad in (0.5, -1, True, None, "3", {0: 1}):
        with pytest.raises(InputError, match="modes"):
            stability(sol, modes=bad)
    assert [sp.m for sp in stability(sol, modes=3, eigenvalues=1).modes] == [0, 1, 2, 3]
    for huge in ([100000], [10**20], range(0, 10**20), [0, 51]):  # m <= n / 2 = 50
        with pytest.raises(InputError, match="at most m = 50"):
            stability(sol, modes=huge)
    assert [sp.m for sp in stability(sol, modes=[50], eigenvalues=1).modes] == [50]


def test_the_trace_option_examines_every_point_and_is_saved(tmp_path):
    br = casshell.trace("volvox", "classical", "k", 4.8, 5.0, n=120, params={"w": 0.8}, levels=1,
                        contact=False, progress=False, modes=1)
    az = br.azimuthal
    assert az["examined"] and az["m0_matches"] and az["modes"] == [0, 1]
    assert len(az["points"]) == len(br.points) and az["first"] is None
    back = casshell.Branch.load(br.save(tmp_path / "b.json"))
    assert back.azimuthal["m0_matches"] and len(back.azimuthal["points"]) == len(br.points)
    with pytest.raises(InputError, match="modes"):
        casshell.TraceOptions(modes=-1)


def test_the_spectra_are_those_of_the_direct_route():
    """The jet's closed-form phi-integral and the bordered Lanczos against the direct
    route (the Hessian in the amplitudes sampled in phi on 2m + 4 points, a dense
    generalised eigensolver on a basis of the rigid motions' complement, refined by
    shift-invert Lanczos; the inertia from the dense eigenvalues): the sphere and a
    Volvox state on the S-curve's lower part, both models; measured agreement 3e-9 at
    worst (the direct route's own rounding: its eigenvalues change by up to 7e-8 at
    n = 400 when the phi samples move)."""
    from casshell.azimuthal.spectrum import _dense_reference

    cases = [("sphere", "classical", dict(f=1.0, k0=1.0), (0, 3)),
             ("volvox", "classical", dict(k=5.0, w=0.8), (1, 2)),
             ("volvox", "large-bending", dict(k=4.0, w=0.8), (1,))]
    for scene, model, kw, modes in cases:
        sol = casshell.solve(scene, model, n=120, error_estimate=False, params=kw)
        st = stability(sol, modes=modes, eigenvalues=6)
        for sp in st.modes:
            lam, neg = _dense_reference(st.system, sp.m, 6)
            assert sp.n_negative == neg, (scene, model, sp.m)
            assert np.allclose(sp.eigenvalues, lam, rtol=1e-8, atol=0), (scene, model, sp.m,
                                                                        sp.eigenvalues, lam)


def test_a_registered_model_gets_stability_from_its_general_density(monkeypatch):
    """A model registered with casshell.register() is examined if it defines
    general_density (here the classical energy under another name: the same spectra),
    and refused with a clear error if it does not.  (Interpreted: no compilation of the
    renamed model's node functions.)"""
    from casshell.errors import InputError
    from casshell.problem.models import Classical, EnergyModel, MODELS

    class Renamed(Classical):
        name = "classical-renamed-for-stability"

    class Flat(EnergyModel):
        name = "no-general-density-for-stability"
        equation = "none"

        def parts(self, es, ephi, Ks, Kphi, t, moduli):
            return Classical().parts(es, ephi, Ks, Kphi, t, moduli)

    for md in (Renamed(), Flat()):
        if md.name not in MODELS:
            casshell.register(md)
    monkeypatch.setenv("CASSHELL_JIT", "0")
    ref = stability(casshell.solve("sphere", "classical", n=100, params={"f": 1.1, "k0": 1.0},
                                   error_estimate=False), modes=2, eigenvalues=3)
    got = stability(casshell.solve("sphere", "classical-renamed-for-stability", n=100,
                                   params={"f": 1.1, "k0": 1.0}, error_estimate=False),
                    modes=2, eigenvalues=3)
    for a, b in zip(ref.modes, got.modes):
        assert np.allclose(a.eigenvalues, b.eigenvalues, rtol=1e-12)
    sol = casshell.solve("sphere", "no-general-density-for-stability", n=100,
                         params={"f": 1.1, "k0": 1.0},
                         error_estimate=False)
    with pytest.raises(InputError, match="defines no non-axisymmetric density"):
        stability(sol, modes=1)
