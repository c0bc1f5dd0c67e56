"""Stability of axisymmetric equilibria against non-axisymmetric perturbations: the
second variation of the general shell energy in azimuthal modes m."""
