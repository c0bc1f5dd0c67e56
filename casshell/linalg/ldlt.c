/* Banded LDL^T without pivoting of a symmetric matrix, its inertia and solve
   (casshell.linalg.ldlt).  Row-major storage of the lower band: A[i][j] at
   a[i*V + (j - i + kl)] for i - kl <= j <= i, V = kl + 1.  The factorisation overwrites
   the strictly lower band with the unit lower factor L and the diagonal with D.  The
   update of each pivot runs along rows (contiguous): it vectorises. */
#include <math.h>

/* Factorise in place, a panel of PANEL pivots at a time.  rowmax[k] is the largest
   |A[k][j]| over row k of the symmetric matrix (given by the caller); a pivot with
   |d_k| <= tol * rowmax[k] (or not finite) stops the factorisation: returns -(k + 1).
   Else returns the number of negative pivots.  w is a work array of
   casshell_ldlt_work(kl) doubles.

   Within a panel (pivots k0 .. k0 + nb - 1) each column is gathered into a contiguous
   vector, updated by the panel's earlier pivots (left-looking), its pivot tested and
   its multipliers stored; then ONE update of the rows the panel reaches (rows k0 + nb
   .. k0 + nb - 1 + kl, their columns from k0 + nb on) subtracts the PANEL rank-1 terms
   together, so that each load and store of the band serves PANEL multiply-adds (the
   right-looking update of one pivot at a time is bound by the band's loads and
   stores).  The columns' vectors are zero beyond the band and the matrix's end, so
   the inner loops need no tests. */
#ifndef PANEL
#define PANEL 4
#endif

int casshell_ldlt_work(int kl) { return 2 * PANEL * (kl + PANEL); }

int casshell_ldlt_factor(double *a, int n, int kl, double tol, const double *rowmax,
                         double *w) {
  long V = kl + 1;
  int L = kl + PANEL; /* the length of a column's vector: rows k0 .. k0 + PANEL - 1 + kl */
  double *cc[PANEL], *ll[PANEL]; /* column p's values (c) and multipliers (l), row k0 + r */
  int k0, p, q, r, t, s, neg = 0;
  for (q = 0; q < PANEL; ++q) {
    cc[q] = w + (long)(2 * q) * L;
    ll[q] = w + (long)(2 * q + 1) * L;
  }
  for (k0 = 0; k0 < n; k0 += PANEL) {
    int nb = n - k0 < PANEL ? n - k0 : PANEL;
    for (p = 0; p < PANEL; ++p) {
      double *c = cc[p], *l = ll[p];
      for (r = 0; r < L; ++r) c[r] = l[r] = 0.0;
      if (p >= nb) continue; /* (a last panel of fewer pivots: zero columns) */
      long k = k0 + p;
      int hi = (p + kl < n - 1 - k0 ? p + kl : n - 1 - k0); /* column k: rows k0 + p .. k0 + hi */
      for (r = p; r <= hi; ++r) c[r] = a[(k0 + r) * V + (k - (k0 + r) + kl)];
      for (q = 0; q < p; ++q) { /* the panel's earlier pivots (L[k][k0 + q] = ll[q][p]) */
        double f = ll[q][p];
        const double *cq = cc[q];
        if (f != 0.0)
          for (r = p; r <= hi; ++r) c[r] -= f * cq[r];
      }
      double d = c[p];
      if (!(fabs(d) > tol * rowmax[k]) || !isfinite(d)) return -(int)(k + 1);
      if (d < 0) ++neg;
      double inv = 1.0 / d;
      a[k * V + kl] = d;
      c[p] = 0.0;
      for (r = p + 1; r <= hi; ++r) {
        l[r] = c[r] * inv;
        a[(k0 + r) * V + (k - (k0 + r) + kl)] = l[r];
      }
    }
    /* the rows the panel reaches beyond it: i = k0 + PANEL + t, columns k0 + PANEL + s,
       s <= t (a last panel of fewer pivots reaches no rows beyond the matrix's end) */
    int m = n - k0 - PANEL < kl ? n - k0 - PANEL : kl;
    for (t = 0; t < m; ++t) {
      long i = k0 + PANEL + t;
      double *row = a + i * V + (kl - i) + k0 + PANEL; /* row[s] = A[i][k0 + PANEL + s] */
      double cf[PANEL];
      int any = 0;
      for (q = 0; q < PANEL; ++q) {
        cf[q] = cc[q][PANEL + t];
        any |= cf[q] != 0.0;
      }
      if (!any) continue;
#if PANEL == 4
      {
        const double *l0 = ll[0] + PANEL, *l1 = ll[1] + PANEL, *l2 = ll[2] + PANEL,
                     *l3 = ll[3] + PANEL;
        double c0 = cf[0], c1 = cf[1], c2 = cf[2], c3 = cf[3];
        for (s = 0; s <= t; ++s) row[s] -= c0 * l0[s] + c1 * l1[s] + c2 * l2[s] + c3 * l3[s];
      }
#else
      for (s = 0; s <= t; ++s) {
        double u = 0.0;
        for (q = 0; q < PANEL; ++q) u += cf[q] * ll[q][PANEL + s];
        row[s] -= u;
      }
#endif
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
