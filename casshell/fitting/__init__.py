"""Fitting the theories to measured shapes: which intrinsic geometry (k, w, fp, ...) and
which theory give an observed midline, and how sure the answer is
(:func:`casshell.fit`, :func:`casshell.fit_theories`)."""
