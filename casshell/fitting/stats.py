"""How sure a fit is: covariance, intervals, correlations, identifiability and the
information criteria, from the weighted Jacobian at the optimum (Gauss-Newton).

With residuals r (m) and their Jacobian J (m x p) at the optimum, the covariance of
the fitted unknowns is ``s^2 (J^T J)^-1``, with ``s^2 = RSS / (m - p)`` (the noise
estimated from the residual) unless the weights were absolute (1 / sigma of each
point: then ``s = 1`` and RSS is chi^2).  95 % intervals are +- t(0.975, m - p) standard
errors.  Identifiability: the singular values of J with each column scaled by its
unknown's magnitude (at least 0.1; the offset's at least 1, the undeformed radius:
relative sensitivities); a right singular vector whose relative
standard error ``s / sigma_i`` exceeds 1 (the data cannot fix that combination to
within its own size), or whose singular value is below 1e-8 of the largest, is a
combination the data do not determine: it is named, and the intervals of the unknowns
it loads (|v_j| > 0.3) are not given.  AIC = m ln(RSS / m) + 2 p and BIC = m ln(RSS / m)
+ p ln m (chi^2 + 2 p and chi^2 + p ln m with absolute weights, and then the chi^2
test's p-value: a small one says the model does not fit to within the given noise).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats as _st

__all__ = ["fit_statistics"]

_LOAD = 0.3  # |loading| of an unknown on an undetermined combination that voids its interval


def fit_statistics(J: np.ndarray, r: np.ndarray, q: np.ndarray, names: tuple[str, ...],
                   absolute: bool) -> dict:
    m, p = J.shape
    dof = m - p
    rss = float(r @ r)
    s2 = 1.0 if absolute else (rss / dof if dof > 0 else math.nan)
    U, S, Vt = np.linalg.svd(J, full_matrices=False)
    keep = S > 1e-12 * S[0] if S[0] > 0 else np.zeros_like(S, dtype=bool)
    inv = np.where(keep, 1.0 / np.where(keep, S, 1.0) ** 2, np.inf)
    cov = (Vt.T * np.where(np.isfinite(inv), inv, 0.0)) @ Vt * s2
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    if not keep.all():  # a direction with no information: infinite variance along it
        lost = np.abs(Vt[~keep]).max(axis=0) > 1e-8
        std = np.where(lost, np.inf, std)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = cov / np.outer(std, std)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    t = float(_st.t.ppf(0.975, dof)) if dof > 0 else math.inf
    # relative sensitivities: identifiability independent of the unknowns' units (an
    # offset, z0, relative to the undeformed radius: its value may be anything near 0)
    mag = np.maximum(np.abs(q), [1.0 if n == "z0" else 0.1 for n in names])
    Sr, Vr = np.linalg.svd(J * mag, full_matrices=False)[1:]
    undetermined, voided = [], np.zeros(p, dtype=bool)
    for i, s in enumerate(Sr):
        rel = math.sqrt(s2) / s if s > 0 else math.inf
        if rel > 1.0 or s < 1e-8 * Sr[0]:
            v = Vr[i] / np.abs(Vr[i]).max()
            terms = " ".join(f"{c:+.2f} ({n}/{g:.3g})"
                             for c, n, g in zip(v, names, mag) if abs(c) > 0.05)
            undetermined.append({"combination": terms,
                                 "relative_error": float(rel), "singular_value": abs(float(s)),
                                 "unknowns": [n for c, n in zip(v, names) if abs(c) > _LOAD]})
            voided |= np.abs(v) > _LOAD
    intervals = {n: (None if voided[j] or not math.isfinite(std[j])
                     else [float(q[j] - t * std[j]), float(q[j] + t * std[j])])
                 for j, n in enumerate(names)}
    if absolute:
        aic, bic = rss + 2 * p, rss + p * math.log(m)
    else:
        base = m * math.log(max(rss, 1e-300) / m)
        aic, bic = base + 2 * p, base + p * math.log(m)
    # with absolute weights the residual tests the model: chi^2 on m - p degrees of freedom
    p_value = float(_st.chi2.sf(rss, dof)) if absolute and dof > 0 else math.nan
    return {"points": m, "unknowns": p, "dof": dof, "rss": rss, "p_value": p_value,
            "rms": math.sqrt(rss / m), "noise": math.sqrt(s2) if not absolute else math.nan,
            "chi2": rss if absolute else math.nan,
            "std": {n: float(std[j]) for j, n in enumerate(names)},
            "intervals": intervals, "t": t,
            "correlation": corr.tolist(), "names": list(names),
            "singular_values": [float(s) for s in Sr], "undetermined": undetermined,
            "aic": aic, "bic": bic}
