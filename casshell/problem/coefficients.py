"""Coefficient functions of the large-bending parameter eta (Haas & Goldstein).

The effective 2D energy density eq:edensk of the paper is a quadratic form in the shell
strains (E_s, E_phi) and curvature strains (K_s, K_phi) whose coefficients are functions
of the large-bending parameter ``eta = k0s * t / (2 * f0s * f0phi)`` (eq:eta) only.
They are defined in eq:coeffs (alpha_*, beta_*, gamma_*) and eq:coeffs2 (the barred
alpha_ss, alpha_sphi, beta_ss, beta_sphi); eq:ebend defines k(eta).

Why this module is more than a transcription of the closed forms:

* Near eta = 0 several closed forms are differences of terms that diverge like 1/eta,
  1/eta**2 or (for k) 1/eta**4, so they lose all digits in floating point (and are 0/0
  at eta = 0).  For |eta| < SERIES_THRESHOLD they are replaced by their Taylor series,
  whose exact rational coefficients were generated once, offline, with sympy and pasted
  below (_SERIES).  Above the threshold the closed forms are used.
* Near |eta| = 1 the factor 1 - eta**2 is formed as (1 - eta)*(1 + eta) (exact there).
* b_phiphi = beta_phiphi has a simple zero at eta = +-sqrt((5 - sqrt(13))/6) = +-0.48209;
  its numerator is factorised about that root with the root held in double-double
  precision, so the relative accuracy survives there too.
* The rational coefficients are written in terms of om = 1 - eta**2 so that no
  cancellation occurs (e.g. alpha_phiphi = 3 + 1/om**2).

Measured against a 50-digit mpmath evaluation of the paper's closed forms, every function
here has relative error below ~5e-15 on |eta| < 1 (see tests/test_coefficients.py).

The same casadi expression graph serves two uses: ``coefficients_sx`` (symbolic, SX or MX,
differentiable, switching with ``casadi.if_else``; the closed-form branch is evaluated at a
guarded argument so that neither branch, nor any derivative, produces inf/NaN), and
``coefficients`` / ``raw_coefficients`` / ``k_bend`` (numpy), which evaluate a cached
``casadi.Function`` built from exactly that graph.

Independent check done while writing this module: integrating the integrand of eq:I2
(from eq:a1b1) over x in (-eta, eta) reproduces every coefficient of eq:coeffs, *provided*
the mixed terms E_phi L_s, E_s L_phi, E_phi L_phi inside the 1/lambda bracket of eq:I2 have
the opposite sign to the one printed (recomputing I1 from eq:a1b1 gives that sign); i.e.
eq:I2 has sign typos, eq:coeffs is consistent with eq:a1b1.
"""

from __future__ import annotations

import functools
import os
from fractions import Fraction
from typing import Dict, Mapping

import casadi as ca
import numpy as np

from ..jit import cache_directory, compiled
from ..kernels import BufferedFunction

__all__ = [
    "ENERGY_COEFFS",
    "RAW_COEFFS",
    "SERIES_THRESHOLD",
    "coefficients",
    "coefficients_sx",
    "raw_coefficients",
    "raw_coefficients_sx",
    "k_bend",
    "k_bend_sx",
    "classical_coefficients",
]

#: The ten coefficients of eq:edensk, in the order they appear there.  abar_* and bbar_*
#: are the barred coefficients of eq:coeffs2; a_phiphi = alpha_phiphi,
#: b_phis = beta_phis, b_phiphi = beta_phiphi, g_* = gamma_* of eq:coeffs.
#: (abar_phis = abar_sphi and g_phis = g_sphi.)
ENERGY_COEFFS = (
    "abar_ss", "abar_sphi", "a_phiphi",
    "bbar_ss", "bbar_sphi", "b_phis", "b_phiphi",
    "g_ss", "g_sphi", "g_phiphi",
)

#: Unbarred coefficients of eq:coeffs that enter only through the identities eq:coeffs2.
RAW_COEFFS = ("alpha_ss", "alpha_sphi", "beta_ss", "beta_sphi")

#: |eta| below which the Taylor series replace the closed forms.  At 0.5 the worst closed
#: form (k, cancellation ~ 1/eta**4) is still accurate to ~4e-15 and the series, truncated
#: so that the neglected tail is < 2e-18 relative at eta = 0.5, to ~3e-16.
SERIES_THRESHOLD = 0.5

# Taylor series about eta = 0 of the coefficients whose closed forms cancel there.
# Entry: name -> (p, c) meaning  f(eta) = eta**p * sum_n c[n] * (eta**2)**n.
# Generated offline with sympy 1.x from the paper's closed forms, e.g. for g_ss:
#     e = sympy.symbols('eta'); D = (1 - e**2)**2; A = sympy.atanh(e)
#     f = (e**4 - 2*e**2 + 2)/(4*e**2*D) - A/(2*e**3)
#     s = sympy.Poly(sympy.series(f, e, 0, 2*N + p + 1).removeO(), e)
#     c = [s.coeff_monomial(e**(2*n + p)) for n in range(N)]
# with N = 32 terms (N = 24 for k), enough that the truncation error at |eta| = 0.5 is
# below 2e-18 relative.  The closed forms used were alpha_ss, alpha_sphi, beta_sphi,
# beta_phis, gamma_ss, gamma_sphi of eq:coeffs, bbar_ss of eq:coeffs2 and k of eq:ebend.
_SERIES: Dict[str, tuple] = {
    "alpha_ss": (0, (
        "4", "8/3", "17/5", "30/7", "47/9", "68/11", "93/13", "122/15", "155/17", "192/19",
        "233/21", "278/23", "327/25", "380/27", "437/29", "498/31", "563/33", "632/35",
        "705/37", "782/39", "863/41", "948/43", "1037/45", "1130/47", "1227/49", "1328/51",
        "1433/53", "1542/55", "1655/57", "1772/59", "1893/61", "2018/63",
    )),
    "alpha_sphi": (0, (
        "2", "7/3", "16/5", "29/7", "46/9", "67/11", "92/13", "121/15", "154/17", "191/19",
        "232/21", "277/23", "326/25", "379/27", "436/29", "497/31", "562/33", "631/35",
        "704/37", "781/39", "862/41", "947/43", "1036/45", "1129/47", "1226/49", "1327/51",
        "1432/53", "1541/55", "1654/57", "1771/59", "1892/61", "2017/63",
    )),
    "beta_sphi": (1, (
        "-1/3", "-8/15", "-29/42", "-23/27", "-67/66", "-46/39", "-121/90", "-77/51",
        "-191/114", "-116/63", "-277/138", "-163/75", "-379/162", "-218/87", "-497/186",
        "-281/99", "-631/210", "-352/111", "-781/234", "-431/123", "-947/258", "-518/135",
        "-1129/282", "-613/147", "-1327/306", "-716/159", "-1541/330", "-827/171",
        "-1771/354", "-946/183", "-2017/378", "-1073/195",
    )),
    "beta_phis": (1, (
        "-5/6", "-7/5", "-27/14", "-22/9", "-65/22", "-45/13", "-119/30", "-76/17",
        "-189/38", "-115/21", "-275/46", "-162/25", "-377/54", "-217/29", "-495/62",
        "-280/33", "-629/70", "-351/37", "-779/78", "-430/41", "-945/86", "-517/45",
        "-1127/94", "-612/49", "-1325/102", "-715/53", "-1539/110", "-826/57", "-1769/118",
        "-945/61", "-2015/126", "-1072/65",
    )),
    "g_ss": (0, (
        "1/3", "13/20", "13/14", "43/36", "16/11", "89/52", "59/30", "151/68", "47/19",
        "229/84", "137/46", "323/100", "94/27", "433/116", "247/62", "559/132", "157/35",
        "701/148", "389/78", "859/164", "236/43", "1033/180", "563/94", "1223/196",
        "331/51", "1429/212", "769/110", "1651/228", "442/59", "1889/244", "1007/126",
        "2143/260",
    )),
    "g_sphi": (0, (
        "1/6", "7/30", "9/28", "11/27", "65/132", "15/26", "119/180", "38/51", "63/76",
        "115/126", "275/276", "27/25", "377/324", "217/174", "165/124", "140/99", "629/420",
        "117/74", "779/468", "215/123", "315/172", "517/270", "1127/564", "102/49",
        "1325/612", "715/318", "513/220", "413/171", "1769/708", "315/122", "2015/756",
        "536/195",
    )),
    "bbar_ss": (1, (
        "-5/3", "-14/5", "-27/7", "-44/9", "-65/11", "-90/13", "-119/15", "-152/17",
        "-189/19", "-230/21", "-275/23", "-324/25", "-377/27", "-434/29", "-495/31",
        "-560/33", "-629/35", "-702/37", "-779/39", "-860/41", "-945/43", "-1034/45",
        "-1127/47", "-1224/49", "-1325/51", "-1430/53", "-1539/55", "-1652/57", "-1769/59",
        "-1890/61", "-2015/63", "-2144/65",
    )),
    "k": (0, (
        "13/5", "26/105", "4/35", "184/3465", "3104/135135", "3184/405405", "8464/20675655",
        "-3570256/1178512335", "-15480272/3535537005", "-1137420272/243952053345",
        "-16222939184/3659280800175", "-43759596784/10977842400525",
        "-3318703184176/955072288845675", "-264308090221712/88821722862647775",
        "-672326117323024/266465168587943325", "-1701874077746768/799395505763829975",
        "-22737187594518256/12676128734255018175",
        "-402652459898340944/266198703419355381675",
        "-41872344237047920208/32742440520580711946025",
        "-4583909124703741008688/4223774827154911841037225",
        "-11723325802233293681456/12671324481464735523111675",
        "-1416320054407504440738704/1786656751886527708758746175",
        "-25621086238946084123764336/37519791789617081883933669675",
        "-66575539917647814594823472/112559375368851245651801009025",
    )),
}

# float64 values of the series coefficients (each correctly rounded from the rational).
_SERIES_F = {
    name: (p, tuple(float(Fraction(c)) for c in cs)) for name, (p, cs) in _SERIES.items()
}

# Root of 3 u**2 - 5 u + 1 (u = eta**2) inside |eta| < 1, where b_phiphi changes sign:
# eta0 = sqrt((5 - sqrt(13))/6) = 0.482087254297395612529185057445335580238..., stored as
# _ETA0_HI + _ETA0_LO (double-double); _U1 = (5 + sqrt(13))/6 is the other root in u.
_ETA0_HI = 0.48208725429739561252918505744533558
_ETA0_LO = float(Fraction("0.48208725429739561252918505744533558023812872") - Fraction(_ETA0_HI))
_U1 = 1.4342585459106648821865368779117493  # (5 + sqrt(13))/6


def _horner(coeffs, u):
    acc = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * u + c
    return acc


def _series(name, eta):
    p, cs = _SERIES_F[name]
    s = _horner(cs, eta * eta)
    return s * eta if p else s


def _closed_atanh(eta):
    """Closed forms of eq:coeffs / eq:coeffs2 / eq:ebend that involve artanh(eta).

    Only to be evaluated for |eta| >= SERIES_THRESHOLD (they cancel badly below).
    """
    e = eta
    u = e * e
    om = (1 - e) * (1 + e)  # 1 - eta**2, accurate near |eta| = 1
    d = om * om             # (1 - eta**2)**2
    a = ca.atanh(e)
    return {
        "alpha_ss": (1 + om * om) / d + 2 * a / e,                 # (eta^4-2eta^2+2) = 1+om^2
        "alpha_sphi": 1 / d + a / e,
        "beta_sphi": (((u + 4) * u - 11) * u + 3) / (18 * e * d) - a / (6 * u),
        "beta_phis": -1 / (2 * e * d) + a / (2 * u),
        "g_ss": (1 + om * om) / (4 * u * d) - a / (2 * u * e),
        "g_sphi": ((((u - 2) * u + 1) * u) + 3) / (36 * u * d) - a / (12 * u * e),
        "bbar_ss": -1 / (e * d) + a / u,
        "k": -(e * (((4 * u - 11) * u + 10) * u - 6) + 6 * d * a) / (u * u * e * (3 - 2 * u)),
    }


def _rational(eta):
    """The coefficients that are rational in eta: no cancellation, valid on all |eta| < 1."""
    e = eta
    om = (1 - e) * (1 + e)
    d = om * om
    # 3 eta^4 - 5 eta^2 + 1 = 3 (eta - eta0)(eta + eta0)(eta^2 - _U1), eta0 in double-double
    lo = (e - _ETA0_HI) - _ETA0_LO
    hi = (e + _ETA0_HI) + _ETA0_LO
    return {
        "abar_ss": 4 / d,
        "abar_sphi": 2 / d,
        "a_phiphi": 3 + 1 / d,                          # (3eta^4-6eta^2+4)/(1-eta^2)^2
        "beta_ss": -e * (1 + om) / (2 * d),             # -eta(2-eta^2)/(2(1-eta^2)^2)
        "bbar_sphi": -e * (1 + om) / (3 * d),           # -eta(2-eta^2)/(3(1-eta^2)^2)
        "b_phiphi": e * (lo * hi) * (e * e - _U1) / (2 * d),  # lo*hi: exactly odd
        "g_phiphi": (1 + om * (1 + 10 * om)) / (36 * d),  # (10eta^4-21eta^2+12)/(36(..)^2)
    }


def _as_casadi(eta):
    if isinstance(eta, (ca.SX, ca.MX, ca.DM)):
        return eta
    return ca.DM(np.asarray(eta, dtype=float))


def _all_sx(eta) -> Dict[str, object]:
    """All fifteen functions (ENERGY_COEFFS + RAW_COEFFS + 'k') as casadi expressions.

    For a scalar SX ``eta`` the expressions come from one SX Function of eta, built once
    (and kept on disk, keyed by this module's source, see :func:`_scalar_function`):
    building them operator by operator in Python costs tens of milliseconds, inlining
    the Function microseconds, and the result is the same graph."""
    eta = _as_casadi(eta)
    if isinstance(eta, ca.SX) and eta.is_scalar():
        return dict(zip(_ALL_NAMES, _scalar_function()(eta)))
    return _build_all_sx(eta)


@functools.lru_cache(maxsize=1)
def _scalar_function() -> ca.Function:
    """The SX Function eta -> all coefficients; loaded from the cache directory of
    casshell.jit when this module's source is unchanged, built and saved otherwise."""
    import hashlib
    from pathlib import Path

    key = hashlib.sha256(Path(__file__).read_bytes()).hexdigest()[:24]
    path = cache_directory() / f"coefficients-{key}.casadi"
    if path.exists():
        try:
            return ca.Function.load(str(path))
        except RuntimeError:
            pass
    eta = ca.SX.sym("eta")
    allc = _build_all_sx(eta)
    f = ca.Function("casshell_coefficients_all", [eta], [allc[n] for n in _ALL_NAMES])
    try:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        f.save(str(tmp))
        os.replace(tmp, path)
    except (OSError, RuntimeError):
        pass
    return f


def _build_all_sx(eta) -> Dict[str, object]:
    thr = SERIES_THRESHOLD
    small = ca.fabs(eta) < thr
    # Guarded argument for the closed forms: never below the threshold in magnitude, so the
    # unselected branch (and its derivatives, which casadi also evaluates) stays finite.
    eta_c = ca.if_else(small, thr * ca.DM.ones(eta.shape), eta)
    closed = _closed_atanh(eta_c)
    out = _rational(eta)
    for name in _SERIES:
        out[name] = ca.if_else(small, _series(name, eta), closed[name])
    return {
        "abar_ss": out["abar_ss"],
        "abar_sphi": out["abar_sphi"],
        "a_phiphi": out["a_phiphi"],
        "bbar_ss": out["bbar_ss"],
        "bbar_sphi": out["bbar_sphi"],
        "b_phis": out["beta_phis"],
        "b_phiphi": out["b_phiphi"],
        "g_ss": out["g_ss"],
        "g_sphi": out["g_sphi"],
        "g_phiphi": out["g_phiphi"],
        "alpha_ss": out["alpha_ss"],
        "alpha_sphi": out["alpha_sphi"],
        "beta_ss": out["beta_ss"],
        "beta_sphi": out["beta_sphi"],
        "k": out["k"],
    }


_ALL_NAMES = ENERGY_COEFFS + RAW_COEFFS + ("k",)


def coefficients_sx(eta) -> Dict[str, object]:
    """The ten coefficients of eq:edensk as casadi expressions of ``eta`` (eq:eta).

    ``eta`` is a casadi SX or MX scalar/vector (a number or array is converted to DM).
    Returns a dict keyed by ENERGY_COEFFS.  The series/closed-form switch is a
    ``casadi.if_else``; both branches stay finite for all |eta| < 1, so the result can be
    differentiated (forward or reverse) anywhere there, including eta = 0.
    """
    allc = _all_sx(eta)
    return {n: allc[n] for n in ENERGY_COEFFS}


def raw_coefficients_sx(eta) -> Dict[str, object]:
    """alpha_ss, alpha_sphi, beta_ss, beta_sphi of eq:coeffs as casadi expressions."""
    allc = _all_sx(eta)
    return {n: allc[n] for n in RAW_COEFFS}


def k_bend_sx(eta):
    """k(eta) of eq:ebend as a casadi expression; k(0) = 13/5, k(+-1) = 3."""
    return _all_sx(eta)["k"]


def _evaluate(eta, names) -> Dict[str, np.ndarray]:
    arr = np.asarray(eta)
    if np.iscomplexobj(arr):
        raise ValueError("eta must be real")
    try:
        arr = arr.astype(np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"eta must be convertible to float: {exc}") from None
    shape = arr.shape
    flat = arr.ravel()
    if not np.all(np.isfinite(flat)):
        raise ValueError("eta must be finite (got NaN or inf)")
    if flat.size and np.max(np.abs(flat)) >= 1.0:
        bad = flat[np.abs(flat) >= 1.0][0]
        raise ValueError(
            f"the large-bending coefficients need |eta| < 1 (constriction limit at |eta| = 1);"
            f" got eta = {bad!r}"
        )
    if flat.size == 0:
        return {n: np.empty(shape) for n in names}
    res = _call_blocks(flat)
    idx = {n: i for i, n in enumerate(_ALL_NAMES)}
    return {n: res[idx[n]].reshape(shape) for n in names}


_BLOCK = 1024


@functools.lru_cache(maxsize=1)
def _stacked_function() -> ca.Function:
    """All coefficients as one dense column, compiled (see casshell.jit)."""
    eta = ca.SX.sym("eta")
    allc = _all_sx(eta)
    return compiled(ca.Function("casshell_coefficients_stacked", [eta],
                                [ca.densify(ca.vertcat(*[allc[n] for n in _ALL_NAMES]))]),
                    fma=False)


@functools.lru_cache(maxsize=16)
def _mapped_function(size: int):
    return BufferedFunction(_stacked_function().map(size))


def _call_blocks(flat: np.ndarray):
    """Evaluate the cached Function on a 1-D array, in mapped blocks (padded with zeros)."""
    n = flat.size
    size = _BLOCK if n >= _BLOCK else 1 << max(0, (n - 1).bit_length())
    nblk = -(-n // size)
    padded = np.zeros(nblk * size)
    padded[:n] = flat
    fm = _mapped_function(size)
    out = np.concatenate([fm(blk[None, :]) for blk in padded.reshape(nblk, size)], axis=1)
    return [out[i, :n] for i in range(len(_ALL_NAMES))]


def coefficients(eta) -> Dict[str, np.ndarray]:
    """The ten coefficients of eq:edensk (eq:coeffs, eq:coeffs2) at numeric ``eta``.

    ``eta`` is array-like; each value is a float64 array of the same shape.  Evaluated by a
    cached casadi.Function of coefficients_sx, so numeric and symbolic values agree exactly.
    Raises ValueError unless all eta are finite with |eta| < 1.
    """
    return _evaluate(eta, ENERGY_COEFFS)


def raw_coefficients(eta) -> Dict[str, np.ndarray]:
    """alpha_ss, alpha_sphi, beta_ss, beta_sphi of eq:coeffs at numeric ``eta``.

    Only needed for the identities eq:coeffs2 (abar_ss = alpha_ss - 4 eta beta_ss +
    4 eta^2 gamma_ss, ...); same accuracy and validation as ``coefficients``.
    """
    return _evaluate(eta, RAW_COEFFS)


def k_bend(eta) -> np.ndarray:
    """k(eta) of eq:ebend at numeric ``eta`` (array of eta's shape); 13/5 <= k < 3."""
    return _evaluate(eta, ("k",))["k"]


_CLASSICAL = {
    "abar_ss": Fraction(4),
    "abar_sphi": Fraction(2),
    "a_phiphi": Fraction(4),
    "bbar_ss": Fraction(0),
    "bbar_sphi": Fraction(0),
    "b_phis": Fraction(0),
    "b_phiphi": Fraction(0),
    "g_ss": Fraction(1, 3),
    "g_sphi": Fraction(1, 6),
    "g_phiphi": Fraction(1, 3),
}


def classical_coefficients() -> Dict[str, float]:
    """The eta = 0 values of ENERGY_COEFFS: the classical shell of eq:edens2.

    abar_ss = a_phiphi = 4, abar_sphi = 2 (stretching modulus 4C, nu = 1/2), no coupling,
    g_ss = g_phiphi = 1/3, g_sphi = 1/6 (bending modulus C/3).  Equal to the leading terms
    of the series in _SERIES and to the rational forms at eta = 0.
    """
    return {n: float(v) for n, v in _CLASSICAL.items()}
