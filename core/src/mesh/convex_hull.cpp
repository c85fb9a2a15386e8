// Incremental convex hull: start from a tetrahedron of extreme points, add every point outside the
// current hull by replacing the faces it sees with a fan to their horizon. O(points × faces), fine
// for collision meshes (hundreds to a few thousand vertices).
#include "capstack/mesh/triangle_mesh.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <map>
#include <random>
#include <set>

namespace capstack::mesh {
namespace {

struct Face {
  std::array<int, 3> v;
  Eigen::Vector3d normal;  // unit, outward
  double offset = 0.0;     // normal · x = offset on the plane
  bool alive = true;
};

Face makeFace(const std::vector<Eigen::Vector3d>& p, int a, int b, int c, const Eigen::Vector3d& inside) {
  Face f{{a, b, c}, (p[b] - p[a]).cross(p[c] - p[a]), 0.0, true};
  const double n = f.normal.norm();
  f.normal = n > 0.0 ? Eigen::Vector3d(f.normal / n) : Eigen::Vector3d::UnitZ();
  f.offset = f.normal.dot(p[a]);
  if (f.normal.dot(inside) > f.offset) {  // wrong orientation: flip
    std::swap(f.v[1], f.v[2]);
    f.normal = -f.normal;
    f.offset = -f.offset;
  }
  return f;
}

ConvexHull degenerate(const std::vector<Eigen::Vector3d>& points) {
  ConvexHull h;
  h.vertices = points;
  return h;
}

}  // namespace

ConvexHull convexHull(const std::vector<Eigen::Vector3d>& input) {
  if (input.size() < 4) return degenerate(input);
  Eigen::Vector3d lo = input[0], hi = input[0];
  for (const Eigen::Vector3d& q : input) {
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  const double size = std::max((hi - lo).norm(), 1e-12);
  // Mesh files hold many coplanar points (and float-rounded ones): joggle them by 1e-7 of the set's
  // size (qhull's 'QJ' idea) so that no four are coplanar, insert them in a shuffled order, and
  // report the hull with the original coordinates. The volume moves by ~1e-7 relative.
  std::vector<Eigen::Vector3d> points(input.size());
  std::vector<std::size_t> order(input.size());
  {
    std::mt19937 rng(20260101);
    std::uniform_real_distribution<double> jog(-1e-7 * size, 1e-7 * size);
    for (std::size_t i = 0; i < input.size(); ++i) {
      order[i] = i;
      points[i] = input[i] + Eigen::Vector3d(jog(rng), jog(rng), jog(rng));
    }
    std::shuffle(order.begin(), order.end(), rng);
  }
  const double eps = 1e-12 * size;

  // Initial tetrahedron: two far points, the farthest from their line, the farthest from their plane.
  const std::size_t n = points.size();
  std::size_t i0 = 0, i1 = 0, i2 = 0, i3 = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (points[i].x() < points[i0].x()) i0 = i;
  double best = -1.0;
  for (std::size_t i = 0; i < n; ++i)
    if (const double d = (points[i] - points[i0]).squaredNorm(); d > best) { best = d; i1 = i; }
  const Eigen::Vector3d u = (points[i1] - points[i0]).normalized();
  best = -1.0;
  for (std::size_t i = 0; i < n; ++i)
    if (const double d = (points[i] - points[i0]).cross(u).squaredNorm(); d > best) { best = d; i2 = i; }
  if (std::sqrt(best) <= 1e-6 * size) return degenerate(input);
  const Eigen::Vector3d nrm = (points[i1] - points[i0]).cross(points[i2] - points[i0]).normalized();
  best = -1.0;
  for (std::size_t i = 0; i < n; ++i)
    if (const double d = std::abs(nrm.dot(points[i] - points[i0])); d > best) { best = d; i3 = i; }
  if (best <= 1e-6 * size) return degenerate(input);

  const int a = static_cast<int>(i0), b = static_cast<int>(i1), c = static_cast<int>(i2), d = static_cast<int>(i3);
  const Eigen::Vector3d inside = 0.25 * (points[i0] + points[i1] + points[i2] + points[i3]);
  std::vector<Face> faces{makeFace(points, a, b, c, inside), makeFace(points, a, b, d, inside),
                          makeFace(points, a, c, d, inside), makeFace(points, b, c, d, inside)};
  std::vector<std::size_t> visible;
  std::set<std::pair<int, int>> edges;
  for (const std::size_t i : order) {
    const int pi = static_cast<int>(i);
    if (pi == a || pi == b || pi == c || pi == d) continue;
    visible.clear();
    for (std::size_t f = 0; f < faces.size(); ++f)
      if (faces[f].alive && faces[f].normal.dot(points[i]) - faces[f].offset > eps) visible.push_back(f);
    if (visible.empty()) continue;
    edges.clear();
    for (std::size_t f : visible)
      for (int e = 0; e < 3; ++e) edges.insert({faces[f].v[static_cast<std::size_t>(e)], faces[f].v[static_cast<std::size_t>((e + 1) % 3)]});
    for (std::size_t f : visible) {
      faces[f].alive = false;
      for (int e = 0; e < 3; ++e) {
        const int from = faces[f].v[static_cast<std::size_t>(e)], to = faces[f].v[static_cast<std::size_t>((e + 1) % 3)];
        if (edges.count({to, from}) == 0) faces.push_back(makeFace(points, from, to, pi, inside));
      }
    }
    if (faces.size() > 8 * n + 64) {  // compact now and then
      faces.erase(std::remove_if(faces.begin(), faces.end(), [](const Face& f) { return !f.alive; }), faces.end());
    }
  }

  ConvexHull h;
  std::map<int, int> remap;
  for (const Face& f : faces) {
    if (!f.alive) continue;
    std::array<int, 3> t{};
    for (std::size_t k = 0; k < 3; ++k) {
      const auto [it, inserted] = remap.emplace(f.v[k], static_cast<int>(h.vertices.size()));
      if (inserted) h.vertices.push_back(input[static_cast<std::size_t>(f.v[k])]);
      t[k] = it->second;
    }
    h.triangles.push_back(t);
    h.volume += (points[static_cast<std::size_t>(f.v[0])] - inside)
                    .dot((points[static_cast<std::size_t>(f.v[1])] - inside).cross(points[static_cast<std::size_t>(f.v[2])] - inside)) / 6.0;
  }
  return h;
}

}  // namespace capstack::mesh
