"""The deflated Newton search of :mod:`casshell.continuation.deflation` (its module
docstring gives the method): :class:`_Deflated`, damped Newton on one mesh's KKT
equations at a fixed parameter with the known solutions deflated (the operator
``M(z) = prod_r (||z - r||_W^-p + sigma)``), and :func:`deflated_search`, its runs from
the starts and from the points the solutions found suggest.  Also used by deflated
continuation (:mod:`casshell.continuation.defcon`).
"""
from __future__ import annotations

import math

import numpy as np

from .system import ShellSystem

__all__ = ["deflated_search", "SAME_SOLUTION", "POWER", "SHIFT", "PERTURBATIONS", "BETWEEN",
           "MODE_STEPS", "MAX_STALLS"]

POWER = 1.0  # p of the deflation operator
SHIFT = 1.0  # sigma: M -> 1 far from the known solutions
PERTURBATIONS = (0.05, -0.05, 0.2, -0.2, 0.3, -0.3, 0.5, 1.5)
BETWEEN = (0.5, 0.25, 0.75)  # starts on the way between two solutions found
MODE_STEPS = (0.05, -0.05)  # starts along an unstable solution's unstable modes (W-norm)
MAX_STALLS = 10  # steps a deflated run may take without decreasing its merit
SAME_SOLUTION = 1e-6  # W-distance below which a polished solution is a known one


def _distance2(Wx: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """||a - b||_W^2 in the metric of the traces' arclength (weights Wx)."""
    d = a - b
    return float(d @ (Wx * d))


class _Deflated:
    """Deflated Newton on one mesh's KKT equations at a fixed parameter (module
    docstring)."""

    def __init__(self, system: ShellSystem, mu: float):
        self.system, self.mu = system, float(mu)
        self.Wx = np.asarray(system.W[:-1], dtype=float)  # (zero on the multipliers)
        self.known: list[np.ndarray] = []

    def distance2(self, z: np.ndarray, r: np.ndarray) -> float:
        return _distance2(self.Wx, z, r)

    def operator(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """M(z) and grad log M(z)."""
        M, g = 1.0, np.zeros_like(z)
        for r in self.known:
            d = z - r
            n2 = max(float(d @ (self.Wx * d)), 1e-100)  # (no overflow on a known point)
            m = n2 ** (-0.5 * POWER) + SHIFT
            M *= m
            g -= POWER * n2 ** (-0.5 * POWER - 1) * (self.Wx * d) / m
        return M, g

    def residual(self, z: np.ndarray):
        P = self.system.evaluate(np.append(z, self.mu), derivative=False)
        return P, P.F

    def newton(self, z: np.ndarray, max_iter: int) -> tuple[np.ndarray | None, int]:
        """Deflated, damped Newton from z: (the converged iterate or None, iterations)."""
        P, F = self.residual(z)
        stalls = 0
        for it in range(1, max_iter + 1):
            try:
                dz = self.system.factor(P).solve(-F)
            except (np.linalg.LinAlgError, RuntimeError):
                return None, it
            M, g = self.operator(z)
            denom = 1.0 - float(g @ dz)
            step = dz / denom if self.known and abs(denom) > 1e-12 else dz
            merit = M * float(np.linalg.norm(F))
            lam, best = 1.0, None
            while True:
                zt = z + lam * step
                Pt, Ft = self.residual(zt)
                Mt, _ = self.operator(zt)
                value = Mt * float(np.linalg.norm(Ft)) if np.all(np.isfinite(Ft)) else math.inf
                if value < (1 - 1e-4 * lam) * merit:
                    break
                if best is None or value < best[0]:
                    best = (value, lam, zt, Pt, Ft)
                lam *= 0.5
                if lam < 1e-4:  # no decrease: the trial of least merit (a bounded
                    stalls += 1  # number of times: the merit has local minima that
                    if stalls > MAX_STALLS or not math.isfinite(best[0]):  # are not
                        return None, it                          # solutions)
                    _, lam, zt, Pt, Ft = best
                    break
            z, P, F = zt, Pt, Ft
            if np.max(np.abs(lam * step)) <= 1e-10 * (1 + np.max(np.abs(z))):
                return z, it
        return None, max_iter


def deflated_search(defl: _Deflated, starts, polish, reference: np.ndarray, *,
                    max_iter: int, max_solves: int, modes=None, on_run=None):
    """Deflated Newton runs from ``starts`` [(tag, z)] and from the points the solutions
    found suggest (module docstring: between them, moved towards or away from
    ``reference``, and, with ``modes(z) -> [v, ...]``, along the unstable modes of an
    unstable one), each converged iterate polished by ``polish(z) -> z or None`` and
    deflated: ([(tag, iterations, z)] of the new solutions, starts tried, runs, Newton
    iterations, starts left unexplored when the budget of ``max_solves`` runs ran out).
    ``on_run(runs, found)``: called after each run (progress)."""
    queue = list(starts)
    solutions: list[np.ndarray] = []
    hits = []
    tried = solves = iterations = 0
    while queue and solves < max_solves:
        tag, start = queue.pop(0)
        tried += 1
        while solves < max_solves:
            solves += 1
            z, its = defl.newton(np.array(start, dtype=float), max_iter)
            iterations += its
            if on_run is not None:
                on_run(solves, len(hits) + (z is not None))
            if z is None:
                break
            zs = polish(z)
            if zs is None:
                break
            if any(defl.distance2(zs, r) <= SAME_SOLUTION**2 for r in defl.known):
                defl.known.append(z)  # the deflated iterate itself, so as not to return
                continue
            defl.known.append(zs)
            hits.append((tag, its, zs))
            k = len(solutions) + 1
            for j, r in enumerate(solutions):  # between it and each earlier one
                for u in BETWEEN:
                    queue.append((f"{u:g} of the way from solution {k} to {j + 1}",
                                  zs + u * (r - zs)))
            solutions.append(zs)
            for i, v in enumerate(modes(zs) if modes is not None else ()):
                for eps in MODE_STEPS:  # down either side of a saddle's unstable mode
                    queue.insert(0, (f"solution {k} moved {eps:+g} along its unstable mode "
                                     f"{i + 1}", zs + eps * v))
            for eps in PERTURBATIONS:
                queue.append((f"solution {k} moved {eps:+g} towards the undeformed shape",
                              zs + eps * (reference - zs)))
    return hits, tried, solves, iterations, len(queue)
