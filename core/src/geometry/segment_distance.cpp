#include "capstack/geometry/segment_distance.hpp"

#include <cmath>

namespace capstack::geometry::detail {
namespace {

// x*y - z*w with one rounding error overall (Kahan): the rounding error of z*w is recovered
// exactly with an fma and added back.
double difference_of_products(double x, double y, double z, double w) noexcept {
  const double zw = z * w;
  const double err = std::fma(-z, w, zw);
  const double dop = std::fma(x, y, -zw);
  return dop + err;
}

}  // namespace

void cross3_accurate(const double* a, const double* b, double* out) noexcept {
  out[0] = difference_of_products(a[1], b[2], a[2], b[1]);
  out[1] = difference_of_products(a[2], b[0], a[0], b[2]);
  out[2] = difference_of_products(a[0], b[1], a[1], b[0]);
}

bool degenerate_segment_parameters(const PreparedSegment& A, const PreparedSegment& B, double d, double e, double b,
                                   double& s, double& t) noexcept {
  const double a = A.dd;
  const double c = B.dd;
  s = 0.0;
  t = 0.0;
  if (a <= kMinSquaredLength || c <= kMinSquaredLength) {
    if (a > kMinSquaredLength) {
      s = clamp01(-d / a);  // B is a point
    } else if (c > kMinSquaredLength) {
      t = clamp01(e / c);  // A is a point
    }
    return true;
  }
  double n[3];
  cross3_accurate(A.d, B.d, n);
  const double nn = dot3(n, n);
  const double ac = a * c;
  if (nn <= kParallelSine * kParallelSine * ac) {
    // Projection of B's end points onto A's parameter; take the middle of the overlap.
    const double s0 = -d / a;
    const double s1 = (b - d) / a;
    const double lo = s0 < s1 ? s0 : s1;
    const double hi = s0 < s1 ? s1 : s0;
    const double olo = lo > 0.0 ? lo : 0.0;
    const double ohi = hi < 1.0 ? hi : 1.0;
    s = olo <= ohi ? 0.5 * (olo + ohi) : (hi < 0.0 ? 0.0 : 1.0);
    t = clamp01((e + b * s) / c);
    s = clamp01((b * t - d) / a);
    return true;
  }
  // Nearly parallel but not parallel: the general formulas with the accurate normal.
  const double r[3] = {A.p[0] - B.p[0], A.p[1] - B.p[1], A.p[2] - B.p[2]};
  double w[3];
  cross3(B.d, r, w);
  s = clamp01(dot3(w, n) / nn);
  t = clamp01((e + b * s) * B.inv_dd);
  s = clamp01((b * t - d) * A.inv_dd);
  return false;
}

}  // namespace capstack::geometry::detail
