"""Continuation of equilibria in a parameter: the predictor-corrector core, the shell's
KKT system, traces, branches and their analysis."""
