/* Banded LU factorisation with partial pivoting and its solve (casshell.linalg.banded).
   Row-major band storage: A[i][j] at ab[i*W + (j - i + kl)], W = 2 kl + ku + 1, so that
   row i holds columns i - kl ... i + ku + kl (the extra kl for pivoting fill). */
#include <math.h>
int casshell_band_factor(double *ab, int n, int kl, int ku, int *piv) {
  int W = 2 * kl + ku + 1, k, i, j, p;
  for (k = 0; k < n; ++k) {
    int last = k + kl < n - 1 ? k + kl : n - 1;
    int right = k + ku + kl < n - 1 ? k + ku + kl : n - 1;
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
    for (i = k + 1; i <= last; ++i) {
      double *row = ab + i * W + (kl - i);
      double l = row[k] / d;
      row[k] = l;
      if (l != 0.0) {
        const double *top = ab + k * W + (kl - k);
        for (j = k + 1; j <= right; ++j) row[j] -= l * top[j];
      }
    }
  }
  return 0;
}
void casshell_band_solve(const double *ab, int n, int kl, int ku, const int *piv,
                         double *b, int nrhs) {
  int W = 2 * kl + ku + 1, k, i, j, c;
  for (c = 0; c < nrhs; ++c) {
    double *x = b + (long)c * n;
    for (k = 0; k < n; ++k) {
      int last = k + kl < n - 1 ? k + kl : n - 1;
      if (piv[k] != k) { double t = x[k]; x[k] = x[piv[k]]; x[piv[k]] = t; }
      for (i = k + 1; i <= last; ++i) x[i] -= ab[i * W + (k - i + kl)] * x[k];
    }
    for (i = n - 1; i >= 0; --i) {
      int right = i + ku + kl < n - 1 ? i + ku + kl : n - 1;
      const double *row = ab + i * W + (kl - i);
      double s = x[i];
      for (j = i + 1; j <= right; ++j) s -= row[j] * x[j];
      x[i] = s / row[i];
    }
  }
}
