"""Contact checks of deformed shapes (MODEL.md section 6)."""
import numpy as np

from casshell.geometry import _segments_cross, _segments_cross_bruteforce, contact_check

RNG = np.random.default_rng(3)


def test_broad_phase_agrees_with_all_pairs():
    for _ in range(300):
        n = RNG.integers(4, 40)
        p = np.cumsum(RNG.normal(size=(n, 2)), axis=0)
        assert _segments_cross(p) == _segments_cross_bruteforce(p)


def test_circle_does_not_cross_a_looped_curve_does():
    t = np.linspace(0, np.pi, 200)
    circle = np.column_stack([np.sin(t), -np.cos(t)])
    assert not _segments_cross(circle)
    t = np.linspace(0, 4 * np.pi, 400)  # prolate cycloid: one loop per period
    loops = np.column_stack([t - 2 * np.sin(t), -2 * np.cos(t)])
    assert _segments_cross(loops) and _segments_cross_bruteforce(loops)


def test_contact_gap_of_a_sphere_is_its_radius_minus_half_thickness():
    s = np.linspace(0, np.pi, 401)
    out = contact_check(np.sin(s), -np.cos(s), np.full(s.size, 0.1))
    assert not out["self_intersects"] and not out["interpenetrates"]
    assert 0.2 < out["min_gap"] < 2.0


def _random_midlines(count):
    """Random smooth-ish and rough polylines with random thicknesses."""
    for q in range(count):
        n = int(RNG.integers(3, 120))
        if q % 2:
            p = np.cumsum(RNG.normal(size=(n, 2)), axis=0)
        else:
            t = np.linspace(0, RNG.uniform(1, 4) * np.pi, n)
            a = RNG.uniform(0.5, 3)
            p = np.column_stack([t - a * np.sin(t), -a * np.cos(t)])
        yield p, RNG.uniform(0.01, 0.5, size=n)


def test_compiled_crossing_search_agrees_with_all_pairs():
    from casshell.geometry import _library, _segments_cross_numpy

    if _library() is None:
        import pytest
        pytest.skip("no compiler")
    found = 0
    for p, _ in _random_midlines(400):
        expected = _segments_cross_bruteforce(p)
        assert _segments_cross(p) == expected == _segments_cross_numpy(p)
        found += expected
    assert 50 < found < 350  # both outcomes exercised


def test_compiled_min_gap_is_the_minimum_over_all_far_pairs():
    from casshell.geometry import _gap_matrix, _library, _min_far_gap

    if _library() is None:
        import pytest
        pytest.skip("no compiler")
    for p, h in _random_midlines(300):
        A = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])
        G = _gap_matrix(p, A, h)
        np.fill_diagonal(G, np.inf)
        assert abs(_min_far_gap(p, A, h) - float(np.min(G))) <= 1e-14 * (1 + abs(np.min(G)))  # hypot vs sqrt


def test_compiled_contact_check_agrees_with_numpy():
    from casshell.geometry import _contact_check_numpy, _library

    if _library() is None:
        import pytest
        pytest.skip("no compiler")
    for q, (p, h) in enumerate(_random_midlines(300)):
        p = p - [p[:, 0].min() - RNG.uniform(-0.3, 0.3), 0]  # near or across the axis
        ends = (bool(q % 2), bool(q % 3))
        a = contact_check(p[:, 0], p[:, 1], h, ends)
        b = _contact_check_numpy(p[:, 0], p[:, 1], h, ends)
        assert a["self_intersects"] == b["self_intersects"]
        assert a["interpenetrates"] == b["interpenetrates"] or abs(a["min_gap"]) < 1e-12
        assert abs(a["min_gap"] - b["min_gap"]) <= 1e-12 * (1 + abs(b["min_gap"])) \
            or b["min_gap"] > a["min_gap"]  # numpy's subsample search may miss the minimum
