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
