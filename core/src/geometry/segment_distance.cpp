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

}  // namespace capstack::geometry::detail
