"""A third energy model, defined here and nowhere else: the classical shell energy with
a Poisson ratio nu (eq:edens2 is its nu = 1/2 case, the incompressible limit).

    e2d = t Y / (2 (1 - nu^2)) (es^2 + 2 nu es ephi + ephi^2)
        + t^3 Y / (24 (1 - nu^2)) (Ks^2 + 2 nu Ks Kphi + Kphi^2),   Y = 3 (C = 1).

It exists to show (tests/test_architecture.py) that a model is one file: a subclass of
casshell.EnergyModel and one casshell.register() call; with its general (tensor) density
it also gets the stability against non-axisymmetric modes:

    e = t Y / (2 (1 - nu^2)) [(1 - nu) tr E^2 + nu (tr E)^2]
      + t^3 Y / (24 (1 - nu^2)) [(1 - nu) tr K^2 + nu (tr K)^2],

which is the density above for the axisymmetric strains E = diag(es, ephi),
K = diag(Ks, Kphi).
"""
import casshell
from casshell.problem.models.tensorial import frame_strains


class PoissonClassical(casshell.EnergyModel):
    """Classical stretching and bending with Poisson ratio ``nu`` (no coupling)."""

    equation = "eq:edens2 with Poisson ratio nu"
    Y = 3.0

    def __init__(self, nu: float):
        self.nu = float(nu)
        self.name = f"classical-nu{nu:g}"
        super().__init__()

    def parts(self, es, ephi, Ks, Kphi, t, moduli):
        nu, c = self.nu, self.Y / (1 - self.nu**2)
        stretch = 0.5 * t * c * (es**2 + 2 * nu * es * ephi + ephi**2)
        bend = t**3 * c / 24 * (Ks**2 + 2 * nu * Ks * Kphi + Kphi**2)
        return stretch, 0 * es, bend

    def general_density(self, a, b, f0s, f0phi, k0s, k0phi, r, t):
        E, K = frame_strains(a, b, f0s, f0phi, k0s, k0phi, r)
        nu, c = self.nu, self.Y / (1 - self.nu**2)

        def form(A):
            tr = A[0, 0] + A[1, 1]
            return (1 - nu) * (A[0, 0] ** 2 + 2 * A[0, 1] * A[1, 0] + A[1, 1] ** 2) + nu * tr**2

        return 0.5 * t * c * form(E) + t**3 * c / 24 * form(K)


POISSON = casshell.register(PoissonClassical(0.3))
