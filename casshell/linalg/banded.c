/* Banded LU factorisation with partial pivoting and its solve (casshell.linalg.banded).
   Row-major band storage: A[i][j] at ab[i*W + (j - i + kl)], W = 2 kl + ku + 1, so that
   row i holds columns i - kl ... i + ku + kl (the extra kl for pivoting fill). */
#include <math.h>
#include <stdint.h>

/* The loops are written once, inlined for the KKT systems' kl = ku = 5 (constant loop
   bounds away from the last rows: unrolled and vectorised) and for any kl, ku; each
   entry is updated by the same operations in the same order either way. */
#define INLINE static inline __attribute__((always_inline))

INLINE int factor_impl(double *ab, int n, int kl, int ku, int *piv) {
  const int W = 2 * kl + ku + 1;
  int k, i, j, p;
  for (k = 0; k < n; ++k) {
    const int inner = k + ku + kl < n;  /* no row or column cut off by the end */
    const int last = inner ? k + kl : (k + kl < n - 1 ? k + kl : n - 1);
    const int right = inner ? k + ku + kl : (k + ku + kl < n - 1 ? k + ku + kl : n - 1);
    double big = fabs(ab[k * W + kl]);
    p = k;
    for (i = k + 1; i <= last; ++i) {
      double v = fabs(ab[i * W + (k - i + kl)]);
      if (v > big) { big = v; p = i; }
    }
    piv[k] = p;
    if (big == 0.0 || !isfinite(big)) return k + 1;
    if (p != k) {
      for (j = k; j <= right; ++j) {
        double t = ab[k * W + (j - k + kl)];
        ab[k * W + (j - k + kl)] = ab[p * W + (j - p + kl)];
        ab[p * W + (j - p + kl)] = t;
      }
    }
    double d = ab[k * W + kl];
    /* rows k and i > k are disjoint */
    const double *restrict top = ab + k * W + kl + 1;  /* columns k+1 ... right of row k */
    for (i = k + 1; i <= last; ++i) {
      double *restrict row = ab + i * W + (kl - i + k);  /* row i from column k */
      double l = row[0] / d;
      row[0] = l;
      if (l != 0.0) {
        if (inner)
          for (j = 0; j < ku + kl; ++j) row[1 + j] -= l * top[j];
        else
          for (j = 0; j < right - k; ++j) row[1 + j] -= l * top[j];
      }
    }
  }
  return 0;
}

int casshell_band_factor(double *ab, int n, int kl, int ku, int *piv) {
  if (kl == 5 && ku == 5) return factor_impl(ab, n, 5, 5, piv);
  return factor_impl(ab, n, kl, ku, piv);
}

/* The band array of a matrix whose stored entry at ab[slot[t]] is the sum of x[src[t]]
   over its terms t (in the order given), then its factorisation. */
int casshell_band_assemble_factor(double *ab, int n, int kl, int ku, int *piv,
                                  int64_t nterms, const int64_t *slot, const int64_t *src,
                                  const double *x) {
  const int64_t size = (int64_t)n * (2 * kl + ku + 1);
  for (int64_t t = 0; t < size; ++t) ab[t] = 0.0;
  for (int64_t t = 0; t < nterms; ++t) ab[slot[t]] += x[src[t]];
  return casshell_band_factor(ab, n, kl, ku, piv);
}

/* One solve on x in place: forward with L and the interchanges, then back
   substitution by rows of U (the sums in the order of LAPACK's dgbtrs). */
INLINE void solve_impl(const double *ab, int n, int kl, int ku, const int *piv, double *x) {
  const int W = 2 * kl + ku + 1;
  int k, i, j;
  for (k = 0; k < n; ++k) {
    if (piv[k] != k) { double t = x[k]; x[k] = x[piv[k]]; x[piv[k]] = t; }
    const double xk = x[k];
    if (k + kl < n)
      for (i = 1; i <= kl; ++i) x[k + i] -= ab[(k + i) * W + (kl - i)] * xk;
    else
      for (i = 1; k + i < n; ++i) x[k + i] -= ab[(k + i) * W + (kl - i)] * xk;
  }
  for (i = n - 1; i >= 0; --i) {  /* row i of U: columns i + 1 ... i + ku + kl */
    const double *row = ab + i * W + kl;
    double s = x[i];
    if (i + ku + kl < n)
      for (j = 1; j <= ku + kl; ++j) s -= row[j] * x[i + j];
    else
      for (j = 1; i + j < n; ++j) s -= row[j] * x[i + j];
    x[i] = s / row[0];
  }
}

static void band_solve_one(const double *ab, int n, int kl, int ku, const int *piv,
                           double *x) {
  if (kl == 5 && ku == 5) solve_impl(ab, n, 5, 5, piv, x);
  else solve_impl(ab, n, kl, ku, piv, x);
}

void casshell_band_solve(const double *ab, int n, int kl, int ku, const int *piv,
                         double *b, int nrhs) {
  for (int c = 0; c < nrhs; ++c) band_solve_one(ab, n, kl, ku, piv, b + (long)c * n);
}

/* out[order[i]] = (A^-1 b[order])[i]: one right-hand side in the original ordering of
   a reordered matrix (work: n doubles). */
void casshell_band_solve_ordered(const double *ab, int n, int kl, int ku, const int *piv,
                                 const int64_t *order, const double *b, double *work,
                                 double *out) {
  for (int i = 0; i < n; ++i) work[i] = b[order[i]];
  band_solve_one(ab, n, kl, ku, piv, work);
  for (int i = 0; i < n; ++i) out[order[i]] = work[i];
}

/* Inertia of a symmetric banded matrix (the lower band of the same storage) by LDL^T
   without pivoting: the number of negative pivots, or -1 if a pivot is not clearly away
   from zero (|d_k| <= tol * max|row k|), where the caller must use a pivoting method.
   The band array is not modified (a work array of n * (kl + 1) doubles is given). */
int casshell_band_inertia(const double *ab, int n, int kl, int ku, double tol, double *work) {
  int W = 2 * kl + ku + 1, V = kl + 1, k, i, j, neg = 0;
  /* work[i * V + (j - i + kl)] = A[i][j] for i - kl <= j <= i */
  for (i = 0; i < n; ++i)
    for (j = i - kl; j <= i; ++j)
      work[i * V + (j - i + kl)] = j >= 0 ? ab[i * W + (j - i + kl)] : 0.0;
  for (k = 0; k < n; ++k) {
    double d = work[k * V + kl], big = 0.0;
    int last = k + kl < n - 1 ? k + kl : n - 1;
    for (j = k - kl; j <= k + ku; ++j) {
      if (j < 0 || j >= n) continue;
      double v = fabs(ab[k * W + (j - k + kl)]);
      if (v > big) big = v;
    }
    if (!(fabs(d) > tol * big) || !isfinite(d)) return -1;
    if (d < 0) ++neg;
    for (i = k + 1; i <= last; ++i) {
      double aik = work[i * V + (k - i + kl)];
      if (aik == 0.0) continue;
      double l = aik / d;
      for (j = k + 1; j <= i; ++j)
        work[i * V + (j - i + kl)] -= l * work[j * V + (k - j + kl)];
    }
  }
  return neg;
}

/* y = A x and s = |A| |x| in one pass over a CSC matrix (the residual and the scale
   of a componentwise backward error). */
void casshell_csc_apply_abs(int ncol, const int *indptr, const int *indices,
                            const double *data, const double *x, double *y, double *s) {
  for (int j = 0; j < ncol; ++j) {
    double xj = x[j], ax = fabs(xj);
    for (int k = indptr[j]; k < indptr[j + 1]; ++k) {
      int i = indices[k];
      y[i] += data[k] * xj;
      s[i] += fabs(data[k]) * ax;
    }
  }
}
