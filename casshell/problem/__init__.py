"""The problem: scenes (undeformed midline, intrinsic geometry, parameters), energy
models and the large-bending moduli."""
