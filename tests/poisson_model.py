"""A third energy model, defined here and nowhere else: the classical shell energy with
a Poisson ratio nu (eq:edens2 is its nu = 1/2 case, the incompressible limit).

    e2d = t Y / (2 (1 - nu^2)) (es^2 + 2 nu es ephi + ephi^2)
        + t^3 Y / (24 (1 - nu^2)) (Ks^2 + 2 nu Ks Kphi + Kphi^2),   Y = 3 (C = 1).

It exists to show (tests/test_architecture.py) that a model is one file: a subclass of
casshell.EnergyModel and one casshell.register() call.
"""
import casshell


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


POISSON = casshell.register(PoissonClassical(0.3))
