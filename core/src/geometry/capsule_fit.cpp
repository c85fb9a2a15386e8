#include "capstack/geometry/capsule_fit.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace capstack::geometry {
namespace {

struct HalfLengthRadius {
  double h = 0.0;  // half segment length
  double radius = 0.0;
};

// Half segment length for which a capsule of radius R >= rho covers the prism (H, rho).
double covering_half_length(double H, double rho, double R) {
  const double q = R * R - rho * rho;
  return std::max(0.0, H - std::sqrt(std::max(0.0, q)));
}

HalfLengthRadius cover_prism(double H, double rho, CapsuleFitObjective objective) {
  if (objective == CapsuleFitObjective::kTightRadius || H <= 0.0) return {H, rho};
  const double r_max = std::hypot(rho, H);  // h = 0: the circumscribed sphere
  auto volume = [&](double R) { return capsule_volume(R, 2.0 * covering_half_length(H, rho, R)); };
  // Dense scan, then golden-section refinement around the best sample: robust whether or not
  // the volume is unimodal in R.
  constexpr int kSamples = 256;
  int best = 0;
  double best_v = volume(rho);
  for (int i = 1; i <= kSamples; ++i) {
    const double R = rho + (r_max - rho) * static_cast<double>(i) / kSamples;
    const double v = volume(R);
    if (v < best_v) {
      best_v = v;
      best = i;
    }
  }
  const double step = (r_max - rho) / kSamples;
  double lo = rho + step * std::max(0, best - 1);
  double hi = rho + step * std::min(kSamples, best + 1);
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double x1 = hi - g * (hi - lo);
  double x2 = lo + g * (hi - lo);
  double f1 = volume(x1);
  double f2 = volume(x2);
  for (int it = 0; it < 80; ++it) {
    if (f1 <= f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = volume(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = volume(x2);
    }
  }
  double R = 0.5 * (lo + hi);
  if (best_v < volume(R)) R = rho + step * best;
  return {covering_half_length(H, rho, R), R};
}

CapsuleSegment along_axis(const Eigen::Isometry3d& X_LS, const Eigen::Vector3d& axis_S,
                          HalfLengthRadius hr) {
  CapsuleSegment c;
  c.p0 = X_LS * (-hr.h * axis_S);
  c.p1 = X_LS * (hr.h * axis_S);
  c.radius = hr.radius;
  return c;
}

}  // namespace

double capsule_volume(double radius, double segment_length) {
  return std::numbers::pi * radius * radius * (segment_length + 4.0 / 3.0 * radius);
}

CapsuleSegment fit_capsule(const Sphere& sphere, const Eigen::Isometry3d& X_LS) {
  return along_axis(X_LS, Eigen::Vector3d::UnitZ(), {0.0, sphere.radius});
}

CapsuleSegment fit_capsule(const Box& box, const Eigen::Isometry3d& X_LS,
                           CapsuleFitObjective objective) {
  Eigen::Index k = 0;
  box.size.maxCoeff(&k);
  const Eigen::Index i = (k + 1) % 3;
  const Eigen::Index j = (k + 2) % 3;
  const double H = 0.5 * box.size[k];
  const double rho = 0.5 * std::hypot(box.size[i], box.size[j]);
  return along_axis(X_LS, Eigen::Vector3d::Unit(k), cover_prism(H, rho, objective));
}

CapsuleSegment fit_capsule(const Cylinder& cylinder, const Eigen::Isometry3d& X_LS,
                           CapsuleFitObjective objective) {
  return along_axis(X_LS, Eigen::Vector3d::UnitZ(),
                    cover_prism(0.5 * cylinder.length, cylinder.radius, objective));
}

CapsuleSegment fit_capsule(const Capsule& capsule, const Eigen::Isometry3d& X_LS) {
  return along_axis(X_LS, Eigen::Vector3d::UnitZ(), {0.5 * capsule.length, capsule.radius});
}

}  // namespace capstack::geometry
