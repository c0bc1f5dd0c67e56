"""Solvers: Newton's method on the KKT equations (one loop, one rounding floor, one
acceptance rule), the homotopy from the undeformed shape, the nested-mesh cascade of
``solve()`` and the extrapolation of its results."""
