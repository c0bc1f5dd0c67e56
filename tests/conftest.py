"""Shared test problems, traced once per session."""
import os
import sys
from pathlib import Path

import pytest
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).resolve().parent))

# Property tests are seeded: the same examples on every run and machine (no example
# database, no deadline on a shared 2-core machine); HYPOTHESIS_PROFILE=explore draws
# fresh examples for a search by hand.
settings.register_profile("seeded", derandomize=True, database=None, deadline=None)
settings.register_profile("explore", database=None, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "seeded"))


@pytest.fixture(scope="session")
def s_curve():
    """The classical Volvox S-curve at w = 0.7, n = 200 (nested meshes 200 and 100:
    n/4 = 50 does not resolve the steps, so two levels), k = 0 .. 12: two folds."""
    from casshell import trace

    return trace("volvox", "classical", "k", 0.0, 12.0, n=200,
                 params={"w": 0.7}, progress=False, contact=False)


@pytest.fixture(scope="session")
def s_curve_plain():
    """The same branch on one mesh (levels=1): the mesh values alone."""
    from casshell import trace

    return trace("volvox", "classical", "k", 0.0, 12.0, n=200,
                 params={"w": 0.7}, progress=False, levels=1, contact=False)


@pytest.fixture(scope="session")
def lb_branch_64():
    """The large-bending Volvox branch at w = 0.8, k = 0 .. 8, on one mesh n = 64,
    contact-free: two folds and a Maxwell point, cheap (the figures' and displays'
    tests)."""
    from casshell import trace

    return trace("volvox", "large-bending", "k", 0.0, 8.0, n=64, params={"w": 0.8},
                 levels=1, contact=False, progress=False)
