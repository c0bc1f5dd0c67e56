/* Contact checks of a deformed midline (casshell.geometry), exact and in one call.

   Both searches group consecutive points into blocks of B with their bounding boxes:
   a pair of blocks whose boxes cannot hold a crossing (or a gap below the best found)
   is skipped whole, so a smooth midline costs O(n B) plus the few block pairs that
   come near each other, instead of O(n^2). */
#include <math.h>

#define B 16

static void boxes(const double *x, const double *z, int m, int span, double *box) {
  /* box[4 b ...] = (xmin, xmax, zmin, zmax) of points b B ... b B + B - 1 + span */
  int nb = (m + B - 1) / B;
  for (int b = 0; b < nb; ++b) {
    int lo = b * B, hi = lo + B - 1 + span;
    if (hi > m - 1) hi = m - 1;
    double x0 = x[lo], x1 = x[lo], z0 = z[lo], z1 = z[lo];
    for (int i = lo + 1; i <= hi; ++i) {
      if (x[i] < x0) x0 = x[i];
      if (x[i] > x1) x1 = x[i];
      if (z[i] < z0) z0 = z[i];
      if (z[i] > z1) z1 = z[i];
    }
    box[4 * b] = x0; box[4 * b + 1] = x1; box[4 * b + 2] = z0; box[4 * b + 3] = z1;
  }
}

static double box_distance(const double *a, const double *b) {
  double dx = fmax(0.0, fmax(a[0] - b[1], b[0] - a[1]));
  double dz = fmax(0.0, fmax(a[2] - b[3], b[2] - a[3]));
  return sqrt(dx * dx + dz * dz);
}

/* Whether two segments of the polyline (x, z) with m points and index distance >= 2
   cross strictly inside both (the same test as geometry._pairs_cross). */
int casshell_segments_cross(const double *x, const double *z, int m, double *box) {
  int ns = m - 1;
  if (ns < 3) return 0;
  int nb = (ns + B - 1) / B;
  boxes(x, z, m, 1, box); /* block b holds segments b B ... b B + B - 1: points to + 1 */
  for (int a = 0; a < nb; ++a)
    for (int b = a; b < nb; ++b) {
      const double *p = box + 4 * a, *q = box + 4 * b;
      if (p[1] < q[0] || q[1] < p[0] || p[3] < q[2] || q[3] < p[2]) continue;
      int ilo = a * B, ihi = ilo + B < ns ? ilo + B : ns;
      int jlo0 = b * B, jhi = jlo0 + B < ns ? jlo0 + B : ns;
      for (int i = ilo; i < ihi; ++i) {
        double ax = x[i], az = z[i], rx = x[i + 1] - ax, rz = z[i + 1] - az;
        int jlo = jlo0 > i + 2 ? jlo0 : i + 2;
        for (int j = jlo; j < jhi; ++j) {
          double sx = x[j + 1] - x[j], sz = z[j + 1] - z[j];
          double den = rx * sz - rz * sx;
          if (den == 0.0) continue;
          double qx = x[j] - ax, qz = z[j] - az;
          double u = (qx * sz - qz * sx) / den, v = (qx * rz - qz * rx) / den;
          if (u > 0 && u < 1 && v > 0 && v < 1) return 1;
        }
      }
    }
  return 0;
}

/* min over pairs of points far apart along the sheet (|A_i - A_j| > pi max(H_i, H_j))
   of their distance minus half their summed thicknesses; INFINITY if there is none.
   box: 4 nb doubles, hmax: 4 nb doubles (work). */
double casshell_min_far_gap(const double *x, const double *z, const double *A,
                            const double *H, int m, double *box, double *hmax) {
  int nb = (m + B - 1) / B;
  double *hmin = hmax + nb, *alo = hmax + 2 * nb, *ahi = hmax + 3 * nb;
  boxes(x, z, m, 0, box);
  for (int b = 0; b < nb; ++b) {
    int lo = b * B, hi = lo + B < m ? lo + B : m;
    double h = H[lo], g = H[lo], a0 = A[lo], a1 = A[lo];
    for (int i = lo + 1; i < hi; ++i) {
      if (H[i] > h) h = H[i];
      if (H[i] < g) g = H[i];
      if (A[i] < a0) a0 = A[i];
      if (A[i] > a1) a1 = A[i];
    }
    hmax[b] = h; hmin[b] = g; alo[b] = a0; ahi[b] = a1;
  }
  double best = INFINITY;
  for (int a = 0; a < nb; ++a)
    for (int b = a; b < nb; ++b) {
      /* every pair of the two blocks near along the sheet: none counts */
      double span = fmax(ahi[b] - alo[a], ahi[a] - alo[b]);
      if (span <= M_PI * fmin(hmin[a], hmin[b])) continue;
      if (box_distance(box + 4 * a, box + 4 * b) - 0.5 * (hmax[a] + hmax[b]) >= best)
        continue;
      int ilo = a * B, ihi = ilo + B < m ? ilo + B : m;
      int jlo0 = b * B, jhi = jlo0 + B < m ? jlo0 + B : m;
      for (int i = ilo; i < ihi; ++i) {
        int jlo = jlo0 > i + 1 ? jlo0 : i + 1;
        for (int j = jlo; j < jhi; ++j) {
          double h = H[i] > H[j] ? H[i] : H[j];
          if (fabs(A[i] - A[j]) <= M_PI * h) continue;
          double dx = x[i] - x[j], dz = z[i] - z[j];
          double g = sqrt(dx * dx + dz * dz) - 0.5 * (H[i] + H[j]);
          if (g < best) best = g;
        }
      }
    }
  return best;
}

/* The whole check of geometry.contact_check: out[0] = min_gap (far pairs and the mirror
   image across the axis), out[1] = whether the midline crosses itself or the axis away
   from a pole end.  work: 10 (m / B + 2) + m doubles. */
void casshell_contact(const double *x, const double *z, const double *H, int m, int pole0,
                      int pole1, double *work, double *out) {
  int nb = (m + B - 1) / B + 1;
  double *box = work, *hwork = work + 4 * nb, *A = work + 8 * nb;
  A[0] = 0.0;
  for (int i = 1; i < m; ++i) A[i] = A[i - 1] + hypot(x[i] - x[i - 1], z[i] - z[i - 1]);
  int crosses = casshell_segments_cross(x, z, m, box);
  for (int i = pole0 ? 1 : 0; i < (pole1 ? m - 1 : m) && !crosses; ++i)
    if (x[i] < 0) crosses = 1;
  double gap = casshell_min_far_gap(x, z, A, H, m, box, hwork);
  for (int i = 0; i < m; ++i) { /* a part nearer the axis than half its thickness */
    if (pole0 && !(A[i] > M_PI * H[i])) continue;
    if (pole1 && !(A[i] < A[m - 1] - M_PI * H[i])) continue;
    double g = fabs(x[i]) - 0.5 * H[i];
    if (g < gap) gap = g;
  }
  out[0] = gap;
  out[1] = crosses;
}
