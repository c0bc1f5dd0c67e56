/* The Schur complement T = C A^-1 C^T of a sparse border C (k x n) for a banded LU of A
   (casshell.linalg.banded: row-major band storage, L unpermuted, row interchanges in
   order), for a symmetric A (casshell.linalg.border).

   Row c of C is zero before column start[c] (the rows sorted by start, ascending), so
   the column x_c = A^-1 C_c^T is zero before start[c] in the forward elimination up to
   kl rows earlier (an interchange reaches kl rows down), and T[a][b] (start[a] >=
   start[b]) needs x_b only from start[a] on: the backward substitution of column b
   stops at start[b].  Every operation done is one of casshell_band_solve's on the same
   values (those left out act on zeros, or give entries never read); T is filled from
   its lower triangle (A symmetric).  X is the (n - k0) x k work array, row i - k0 of X
   the unknown i of every column (k0 = start[0] - kl or 0). */
void casshell_border_schur(const double *ab, int n, int kl, int ku, const int *piv,
                           int k, const int *start, const int *ptr, const int *idx,
                           const double *val, double *X, double *T) {
  int W = 2 * kl + ku + 1, i, j, c, kk, a, b, m;
  int k0 = k > 0 ? start[0] - kl : n;
  if (k0 < 0) k0 = 0;
  long rows = n - k0;
  for (long q = 0; q < rows * k; ++q) X[q] = 0.0;
  for (c = 0; c < k; ++c)
    for (j = ptr[c]; j < ptr[c + 1]; ++j) X[(long)(idx[j] - k0) * k + c] += val[j];
  /* forward: at step kk the columns with start - kl <= kk (a prefix) */
  m = 0;
  for (kk = k0; kk < n; ++kk) {
    while (m < k && start[m] - kl <= kk) ++m;
    int last = kk + kl < n - 1 ? kk + kl : n - 1;
    double *xk = X + (long)(kk - k0) * k;
    if (piv[kk] != kk) {
      double *xp = X + (long)(piv[kk] - k0) * k;
      for (c = 0; c < m; ++c) { double t = xk[c]; xk[c] = xp[c]; xp[c] = t; }
    }
    for (i = kk + 1; i <= last; ++i) {
      double l = ab[i * W + (kk - i + kl)];
      double *xi = X + (long)(i - k0) * k;
      for (c = 0; c < m; ++c) xi[c] -= l * xk[c];
    }
  }
  /* backward: at row i the columns with start <= i (a prefix) */
  m = k;
  for (i = n - 1; i >= (k > 0 ? start[0] : n); --i) {
    while (m > 0 && start[m - 1] > i) --m;
    int right = i + ku + kl < n - 1 ? i + ku + kl : n - 1;
    const double *row = ab + i * W + (kl - i);
    double *xi = X + (long)(i - k0) * k;
    for (j = i + 1; j <= right; ++j) {
      double r = row[j];
      const double *xj = X + (long)(j - k0) * k;
      for (c = 0; c < m; ++c) xi[c] -= r * xj[c];
    }
    for (c = 0; c < m; ++c) xi[c] /= row[i];
  }
  /* T[a][b] = C_a . x_b for b <= a, mirrored */
  for (a = 0; a < k; ++a) {
    double *ta = T + (long)a * k;
    for (b = 0; b <= a; ++b) ta[b] = 0.0;
    for (j = ptr[a]; j < ptr[a + 1]; ++j) {
      double v = val[j];
      const double *xj = X + (long)(idx[j] - k0) * k;
      for (b = 0; b <= a; ++b) ta[b] += v * xj[b];
    }
    for (b = 0; b < a; ++b) T[(long)b * k + a] = ta[b];
  }
}
