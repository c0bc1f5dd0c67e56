/* Banded LDL^T without pivoting of a symmetric matrix, its inertia and solve
   (casshell.linalg.ldlt).  Row-major storage of the lower band: A[i][j] at
   a[i*V + (j - i + kl)] for i - kl <= j <= i, V = kl + 1.  The factorisation overwrites
   the strictly lower band with the unit lower factor L and the diagonal with D.  The
   updates run along rows (contiguous): they vectorise. */
#include <math.h>

/* Factorise in place, a panel of PANEL pivots at a time.  rowmax[k] is the largest
   |A[k][j]| over row k of the symmetric matrix (given by the caller); a pivot with
   |d_k| <= tol * rowmax[k] (or not finite) stops the factorisation: returns -(k + 1).
   Else returns the number of negative pivots.  w is a work array of
   casshell_ldlt_work(kl) doubles.

   Within a panel (pivots k0 .. k0 + nb - 1) the columns are read into contiguous
   vectors (row by row: a row's panel entries are contiguous), each updated by the
   panel's earlier pivots (left-looking), its pivot tested and its multipliers formed,
   and D and L written back row by row; then ONE update of the rows the panel reaches
   (rows k0 + PANEL .. k0 + PANEL - 1 + kl, their columns from k0 + PANEL on) subtracts
   the PANEL rank-1 terms together, so that each load and store of the band serves
   PANEL multiply-adds (the right-looking update of one pivot at a time is bound by the
   band's loads and stores).  The vectors are zero beyond the band and the matrix's
   end, so the inner loops need no tests. */
#ifndef PANEL
#define PANEL 8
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
    int last = (PANEL - 1 + kl < n - 1 - k0 ? PANEL - 1 + kl : n - 1 - k0); /* rows k0 + r */
    double dd[PANEL];
    for (q = 0; q < PANEL; ++q)
      for (r = 0; r < L; ++r) cc[q][r] = ll[q][r] = 0.0;
    /* the panel's columns, row by row (A[k0 + r][k0 + q], q = lo .. hq, contiguous) */
    for (r = 0; r <= last; ++r) {
      const double *row = a + (long)(k0 + r) * V + (kl - r); /* row[q] = A[k0 + r][k0 + q] */
      int lo = r - kl > 0 ? r - kl : 0, hq = r < nb - 1 ? r : nb - 1;
      for (q = lo; q <= hq; ++q) cc[q][r] = row[q];
    }
    for (p = 0; p < nb; ++p) {
      double *c = cc[p], *l = ll[p];
      long k = k0 + p;
      int hi = (p + kl < last ? p + kl : last); /* column k: rows k0 + p .. k0 + hi */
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
      dd[p] = d;
      c[p] = 0.0;
      for (r = p + 1; r <= hi; ++r) l[r] = c[r] * inv;
    }
    /* D and L into the band, row by row */
    for (r = 0; r <= last; ++r) {
      double *row = a + (long)(k0 + r) * V + (kl - r);
      int lo = r - kl > 0 ? r - kl : 0, hq = r < nb - 1 ? r : nb - 1;
      for (q = lo; q <= hq; ++q) row[q] = q == r ? dd[q] : ll[q][r];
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
#if PANEL == 8
      {
        const double *l0 = ll[0] + PANEL, *l1 = ll[1] + PANEL, *l2 = ll[2] + PANEL,
                     *l3 = ll[3] + PANEL, *l4 = ll[4] + PANEL, *l5 = ll[5] + PANEL,
                     *l6 = ll[6] + PANEL, *l7 = ll[7] + PANEL;
        double c0 = cf[0], c1 = cf[1], c2 = cf[2], c3 = cf[3], c4 = cf[4], c5 = cf[5],
               c6 = cf[6], c7 = cf[7];
        for (s = 0; s <= t; ++s)
          row[s] -= (c0 * l0[s] + c1 * l1[s] + c2 * l2[s] + c3 * l3[s])
                    + (c4 * l4[s] + c5 * l5[s] + c6 * l6[s] + c7 * l7[s]);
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
