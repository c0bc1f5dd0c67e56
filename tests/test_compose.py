"""Every analysis that starts from an equilibrium takes any equilibrium the package
returns: a Solution, a branch point, an equilibrium found by deflation, a saved file."""
import warnings

import pytest

import casshell
from casshell.continuation.equilibrium import as_solution


@pytest.fixture(scope="module")
def found():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", casshell.CasshellWarning)  # (contact-free crossings)
        return casshell.equilibria("volvox", "classical", n=200,
                                   params={"k": 5.0, "w": 0.8}, levels=1)


def test_stability_of_each_equilibrium_that_equilibria_returns(found):
    assert len(found) == 3
    for e in found:
        st = casshell.stability(e, modes=2)
        assert st.n_negative_axisymmetric == e.n_negative
        assert st.modes[0].n_negative == e.n_negative  # mode 0: the axisymmetric inertia


def test_an_equilibrium_as_a_solution_keeps_its_numbers(found, tmp_path):
    for i, e in enumerate(found):
        sol = as_solution(e)
        assert sol.d == e.d and sol.energy == e.energy and sol.n_negative == e.n_negative
        assert sol.error is e.error and sol.n == found.n
        assert abs(sol.d_mesh - e.d_mesh) < 1e-12
    path = tmp_path / "eq.json"
    found.save(path)
    again = as_solution(str(path), 2)
    assert again.d == found.equilibria[2].d
    assert casshell.stability(str(path), modes=[0], index=1).n_negative_axisymmetric == 1


def test_a_trace_starts_from_a_found_equilibrium(found):
    e = found.equilibria[1]  # the saddle
    br = casshell.trace(start_from=e, stop=5.05, progress=False, contact=False, levels=1)
    p = br.points[0]
    assert p.value == 5.0 and abs(p.d - e.d_mesh) < 1e-9 and p.n_negative == 1


def test_a_3d_solve_starts_from_a_found_equilibrium():
    eq = casshell.equilibria("volvox", "classical", n=200, params={"k": 2.0, "w": 0.2}, levels=1)
    a = casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2, guess=eq.equilibria[0],
                         error_estimate=False)
    b = casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2, error_estimate=False)
    assert abs(a.d - b.d) < 1e-9


def test_compare_shells_takes_a_shell_equilibrium_or_a_saved_3d_result(tmp_path):
    """compare_shells of a found equilibrium solves its 3D counterpart from it (the same
    numbers as the 3D result compared directly); a saved 3D file is read back."""
    eq = casshell.equilibria("volvox", "classical", n=200, params={"k": 2.0, "w": 0.2}, levels=1)
    via = casshell.compare_shells(eq.equilibria[0], n=200,
                                  solid={"n": 32, "nz": 2, "error_estimate": False})
    r3 = casshell.solve3d("volvox", params={"k": 2.0, "w": 0.2}, n=32, nz=2, error_estimate=False)
    direct = casshell.compare_shells(r3, n=200)
    assert via["d3"] == pytest.approx(direct["d3"], abs=1e-9)  # (from another start)
    assert via["classical"]["d"] == direct["classical"]["d"]
    saved = casshell.compare_shells(str(r3.save(tmp_path / "r3.json")), n=200)
    assert saved["d3"] == direct["d3"] and saved["classical"]["d"] == direct["classical"]["d"]
    with pytest.raises(casshell.InputError, match="apply to the 3D solve"):
        casshell.compare_shells(r3, n=200, solid={"nz": 2})


def test_anything_else_is_refused_clearly():
    with pytest.raises(casshell.InputError, match="an equilibrium is"):
        casshell.stability(42)
    with pytest.raises(casshell.InputError, match="an equilibrium is"):
        as_solution({"d": 1.0})
