/* Banded LDL^T without pivoting of a symmetric matrix, its inertia and solve
   (casshell.linalg.ldlt).  Row-major storage of the lower band: A[i][j] at
   a[i*V + (j - i + kl)] for i - kl <= j <= i, V = kl + 1.  The factorisation overwrites
   the strictly lower band with the unit lower factor L and the diagonal with D.  The
   update of each pivot runs along rows (contiguous): it vectorises. */
#include <math.h>

/* Factorise in place.  rowmax[k] is the largest |A[k][j]| over row k of the symmetric
   matrix (given by the caller); a pivot with |d_k| <= tol * rowmax[k] (or not finite)
   stops the factorisation: returns -(k + 1).  Else returns the number of negative
   pivots.  c and l are work arrays of kl doubles each. */
int casshell_ldlt_factor(double *a, int n, int kl, double tol, const double *rowmax,
                         double *c, double *l) {
  long V = kl + 1;
  int k, t, s, neg = 0;
  for (k = 0; k < n; ++k) {
    double d = a[k * V + kl];
    int m = (k + kl < n - 1 ? k + kl : n - 1) - k;
    if (!(fabs(d) > tol * rowmax[k]) || !isfinite(d)) return -(k + 1);
    if (d < 0) ++neg;
    double inv = 1.0 / d;
    for (t = 0; t < m; ++t) {
      long i = k + 1 + t;
      c[t] = a[i * V + (k - i + kl)];
      l[t] = c[t] * inv;
    }
    for (t = 0; t < m; ++t) {
      long i = k + 1 + t;
      double ci = c[t];
      double *row = a + i * V + (kl - i) + k + 1; /* row[s] = A[i][k + 1 + s] */
      if (ci != 0.0)
        for (s = 0; s <= t; ++s) row[s] -= ci * l[s];
      row[-1] = l[t];
    }
  }
  return neg;
}

/* Solve L D L^T x = b in place for nrhs right-hand sides (one per row of b). */
void casshell_ldlt_solve(const double *a, int n, int kl, double *b, int nrhs) {
  long V = kl + 1;
  int i, j, r;
  for (r = 0; r < nrhs; ++r) {
    double *x = b + (long)r * n;
    for (i = 0; i < n; ++i) {
      int j0 = i - kl > 0 ? i - kl : 0;
      const double *row = a + (long)i * V + (kl - i);
      double s = x[i];
      for (j = j0; j < i; ++j) s -= row[j] * x[j];
      x[i] = s;
    }
    for (i = 0; i < n; ++i) x[i] /= a[(long)i * V + kl];
    for (i = n - 1; i >= 0; --i) {
      int j0 = i - kl > 0 ? i - kl : 0;
      const double *row = a + (long)i * V + (kl - i);
      double xi = x[i];
      for (j = j0; j < i; ++j) x[j] -= row[j] * xi;
    }
  }
}

/* rowmax[i] = max_j |A[i][j]| over row i of the symmetric matrix whose lower band is a. */
void casshell_ldlt_rowmax(const double *a, int n, int kl, double *rowmax) {
  long V = kl + 1;
  int i, j;
  for (i = 0; i < n; ++i) rowmax[i] = 0.0;
  for (i = 0; i < n; ++i) {
    int j0 = i - kl > 0 ? i - kl : 0;
    const double *row = a + (long)i * V + (kl - i);
    double big = rowmax[i];
    for (j = j0; j <= i; ++j) {
      double v = fabs(row[j]);
      if (v > big) big = v;
      if (v > rowmax[j]) rowmax[j] = v;
    }
    rowmax[i] = big;
  }
}
