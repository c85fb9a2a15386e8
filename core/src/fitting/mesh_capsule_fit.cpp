#include "capstack/fitting/mesh_capsule_fit.hpp"

#include "capstack/geometry/capsule_fit.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace capstack::fitting {
namespace {

struct Circle {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  double r = 0.0;
  bool contains(const Eigen::Vector2d& p) const { return (p - c).norm() <= r * (1.0 + 1e-12) + 1e-15; }
};

Circle circle2(const Eigen::Vector2d& a, const Eigen::Vector2d& b) { return {0.5 * (a + b), 0.5 * (a - b).norm()}; }

Circle circle3(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const Eigen::Vector2d ab = b - a, ac = c - a;
  const double d = 2.0 * (ab.x() * ac.y() - ab.y() * ac.x());
  if (std::abs(d) < 1e-300) {  // collinear: the circle of the farthest two
    Circle best = circle2(a, b);
    for (const Circle& k : {circle2(a, c), circle2(b, c)})
      if (k.r > best.r) best = k;
    return best;
  }
  const Eigen::Vector2d o(ac.y() * ab.squaredNorm() - ab.y() * ac.squaredNorm(), ab.x() * ac.squaredNorm() - ac.x() * ab.squaredNorm());
  const Eigen::Vector2d centre = a + o / d;
  return {centre, (centre - a).norm()};
}

// Minimal enclosing circle (Welzl, iterative; `p` shuffled by the caller).
Circle enclosingCircle(const std::vector<Eigen::Vector2d>& p) {
  if (p.empty()) return {};
  Circle c{p[0], 0.0};
  for (std::size_t i = 1; i < p.size(); ++i) {
    if (c.contains(p[i])) continue;
    c = {p[i], 0.0};
    for (std::size_t j = 0; j < i; ++j) {
      if (c.contains(p[j])) continue;
      c = circle2(p[i], p[j]);
      for (std::size_t k = 0; k < j; ++k)
        if (!c.contains(p[k])) c = circle3(p[i], p[j], p[k]);
    }
  }
  return c;
}

// The best capsule with axis direction u, and its volume.
struct AxisFit {
  geometry::CapsuleSegment capsule;
  double volume = std::numeric_limits<double>::infinity();
};

class AxisEvaluator {
 public:
  explicit AxisEvaluator(const std::vector<Eigen::Vector3d>& points) : points_(points) {
    order_.resize(points.size());
    std::iota(order_.begin(), order_.end(), std::size_t{0});
    std::mt19937 rng(12345);  // fixed: the fit is deterministic
    std::shuffle(order_.begin(), order_.end(), rng);
    xy_.resize(points.size());
    t_.resize(points.size());
    r2_.resize(points.size());
  }

  AxisFit fit(Eigen::Vector3d u) {
    u.normalize();
    const Eigen::Vector3d e1 = u.unitOrthogonal(), e2 = u.cross(e1);
    for (std::size_t k = 0; k < order_.size(); ++k) {
      const Eigen::Vector3d& p = points_[order_[k]];
      xy_[k] = Eigen::Vector2d(e1.dot(p), e2.dot(p));
      t_[k] = u.dot(p);
    }
    const Circle circle = enclosingCircle(xy_);
    double t_lo = t_[0], t_hi = t_[0];
    for (std::size_t k = 0; k < order_.size(); ++k) {
      r2_[k] = (xy_[k] - circle.c).squaredNorm();
      t_lo = std::min(t_lo, t_[k]);
      t_hi = std::max(t_hi, t_[k]);
    }
    const double rho = circle.r, H = 0.5 * (t_hi - t_lo);
    const double r_max = std::hypot(rho, H);
    auto segment = [&](double R, double& ta, double& tb) {
      ta = std::numeric_limits<double>::infinity();
      tb = -ta;
      for (std::size_t k = 0; k < order_.size(); ++k) {
        const double s = std::sqrt(std::max(0.0, R * R - r2_[k]));
        ta = std::min(ta, t_[k] + s);
        tb = std::max(tb, t_[k] - s);
      }
    };
    auto volume = [&](double R) {
      double ta = 0.0, tb = 0.0;
      segment(R, ta, tb);
      return geometry::capsule_volume(R, std::max(0.0, tb - ta));
    };
    // Scan, then golden section around the best sample.
    constexpr int kSamples = 24;
    const double step = (r_max - rho) / kSamples;
    int best = 0;
    double best_v = volume(rho);
    for (int i = 1; i <= kSamples; ++i)
      if (const double v = volume(rho + step * i); v < best_v) { best_v = v; best = i; }
    double lo = rho + step * std::max(0, best - 1), hi = rho + step * std::min(kSamples, best + 1);
    const double g = (std::sqrt(5.0) - 1.0) / 2.0;
    double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), f1 = volume(x1), f2 = volume(x2);
    for (int it = 0; it < 22; ++it) {
      if (f1 <= f2) { hi = x2; x2 = x1; f2 = f1; x1 = hi - g * (hi - lo); f1 = volume(x1); }
      else { lo = x1; x1 = x2; f1 = f2; x2 = lo + g * (hi - lo); f2 = volume(x2); }
    }
    double R = f1 <= f2 ? x1 : x2;
    if (best_v < std::min(f1, f2)) R = rho + step * best;
    double ta = 0.0, tb = 0.0;
    segment(R, ta, tb);
    if (tb < ta) ta = tb = 0.5 * (ta + tb);
    const Eigen::Vector3d base = circle.c.x() * e1 + circle.c.y() * e2;
    AxisFit out;
    out.capsule = {base + ta * u, base + tb * u, R};
    out.volume = geometry::capsule_volume(R, tb - ta);
    return out;
  }

 private:
  const std::vector<Eigen::Vector3d>& points_;
  std::vector<std::size_t> order_;
  std::vector<Eigen::Vector2d> xy_;
  std::vector<double> t_, r2_;
};

double segmentDistance(const geometry::CapsuleSegment& c, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = c.p1 - c.p0;
  const double l2 = d.squaredNorm();
  const double s = l2 > 0.0 ? std::clamp((p - c.p0).dot(d) / l2, 0.0, 1.0) : 0.0;
  return (p - (c.p0 + s * d)).norm();
}

struct Part {
  std::vector<int> triangles;
  geometry::CapsuleSegment capsule;
  double capsule_volume = 0.0;
  double hull_volume = 0.0;
};

std::vector<Eigen::Vector3d> partVertices(const mesh::TriangleMesh& m, const std::vector<int>& tris) {
  std::vector<char> used(m.vertices.size(), 0);
  std::vector<Eigen::Vector3d> out;
  for (int t : tris)
    for (int v : m.triangles[static_cast<std::size_t>(t)])
      if (!used[static_cast<std::size_t>(v)]) {
        used[static_cast<std::size_t>(v)] = 1;
        out.push_back(m.vertices[static_cast<std::size_t>(v)]);
      }
  return out;
}

Part makePart(const mesh::TriangleMesh& m, std::vector<int> tris) {
  Part p;
  p.triangles = std::move(tris);
  const std::vector<Eigen::Vector3d> pts = partVertices(m, p.triangles);
  const mesh::ConvexHull hull = mesh::convexHull(pts);
  p.hull_volume = hull.volume;
  p.capsule = coveringCapsule(pts);
  p.capsule_volume = geometry::capsule_volume(p.capsule.radius, (p.capsule.p1 - p.capsule.p0).norm());
  return p;
}

}  // namespace

double capsuleSignedDistance(const geometry::CapsuleSegment& c, const Eigen::Vector3d& p) {
  return segmentDistance(c, p) - c.radius;
}

geometry::CapsuleSegment coveringCapsule(const std::vector<Eigen::Vector3d>& points) {
  if (points.empty()) return {};
  const mesh::ConvexHull hull = mesh::convexHull(points);
  const std::vector<Eigen::Vector3d>& corners = hull.vertices.empty() ? points : hull.vertices;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : corners) mean += p;
  mean /= static_cast<double>(corners.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& p : corners) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(cov);

  AxisEvaluator eval(corners);
  AxisFit best;
  for (int s = 0; s < 3; ++s) {
    // Pattern search on the direction u = normalize(axis + a e1 + b e2).
    const Eigen::Vector3d axis = pca.eigenvectors().col(s);
    const Eigen::Vector3d e1 = axis.unitOrthogonal(), e2 = axis.cross(e1);
    Eigen::Vector2d x = Eigen::Vector2d::Zero();
    AxisFit cur = eval.fit(axis);
    int evaluations = 0;
    for (double step = 0.25; step > 1e-4 && evaluations < 400;) {
      bool moved = false;
      for (const Eigen::Vector2d& d : {Eigen::Vector2d(step, 0), Eigen::Vector2d(-step, 0), Eigen::Vector2d(0, step), Eigen::Vector2d(0, -step)}) {
        const Eigen::Vector2d y = x + d;
        AxisFit f = eval.fit(axis + y.x() * e1 + y.y() * e2);
        ++evaluations;
        if (f.volume < cur.volume * (1.0 - 1e-9)) { cur = f; x = y; moved = true; break; }
      }
      if (!moved) step *= 0.5;
    }
    if (cur.volume < best.volume) best = cur;
  }
  // Exact containment of every input point, whatever the search's rounding.
  double far = best.capsule.radius;
  for (const Eigen::Vector3d& p : points) far = std::max(far, segmentDistance(best.capsule, p));
  best.capsule.radius = far * (1.0 + 1e-12) + 1e-12;
  return best.capsule;
}

MeshFit fitMesh(const mesh::TriangleMesh& m, const FitOptions& options) {
  MeshFit out;
  std::vector<int> all(m.triangles.size());
  std::iota(all.begin(), all.end(), 0);
  std::vector<Part> parts{makePart(m, all)};
  out.hull_volume = parts[0].hull_volume;
  auto total = [&] {
    double v = 0.0;
    for (const Part& p : parts) v += p.capsule_volume;
    return v;
  };
  while (static_cast<int>(parts.size()) < std::max(1, options.max_capsules) && total() > options.split_ratio * out.hull_volume) {
    std::vector<std::size_t> order(parts.size());
    std::iota(order.begin(), order.end(), std::size_t{0});
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return parts[a].capsule_volume - parts[a].hull_volume > parts[b].capsule_volume - parts[b].hull_volume;
    });
    bool split = false;
    for (std::size_t pi : order) {
      const Part& part = parts[pi];
      if (part.triangles.size() < 2) continue;
      const Eigen::Vector3d a = part.capsule.p0, axis = part.capsule.p1 - part.capsule.p0;
      if (axis.norm() <= 0.0) continue;
      const Eigen::Vector3d u = axis.normalized();
      std::vector<double> t(part.triangles.size());
      for (std::size_t k = 0; k < part.triangles.size(); ++k) {
        const auto& tri = m.triangles[static_cast<std::size_t>(part.triangles[k])];
        const Eigen::Vector3d centroid = (m.vertices[static_cast<std::size_t>(tri[0])] + m.vertices[static_cast<std::size_t>(tri[1])] +
                                          m.vertices[static_cast<std::size_t>(tri[2])]) / 3.0;
        t[k] = u.dot(centroid - a);
      }
      const auto [t_lo, t_hi] = std::minmax_element(t.begin(), t.end());
      double best_volume = part.capsule_volume * (1.0 - options.min_gain);
      std::vector<Part> best;
      for (int c = 1; c <= 7; ++c) {
        const double cut = *t_lo + (*t_hi - *t_lo) * c / 8.0;
        std::vector<int> lo, hi;
        for (std::size_t k = 0; k < t.size(); ++k) (t[k] <= cut ? lo : hi).push_back(part.triangles[k]);
        if (lo.empty() || hi.empty()) continue;
        Part pa = makePart(m, std::move(lo)), pb = makePart(m, std::move(hi));
        if (pa.capsule_volume + pb.capsule_volume < best_volume) {
          best_volume = pa.capsule_volume + pb.capsule_volume;
          best = {std::move(pa), std::move(pb)};
        }
      }
      if (!best.empty()) {
        parts[pi] = std::move(best[0]);
        parts.push_back(std::move(best[1]));
        split = true;
        break;
      }
    }
    if (!split) break;
  }
  for (const Part& p : parts) out.capsules.push_back(p.capsule);
  out.capsule_volume = total();
  return out;
}

}  // namespace capstack::fitting
