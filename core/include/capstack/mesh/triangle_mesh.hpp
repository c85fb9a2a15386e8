#pragma once
// Triangle meshes read from STL, COLLADA (.dae) and OBJ files (through assimp), and their convex hull.

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace capstack::mesh {

// Vertices and triangles in the mesh file's frame (metres after `scale`). Only vertices some
// triangle uses are kept (COLLADA files list unused ones), each position once.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;  // indices into vertices
};

// Reads every mesh of the file's scene with its node transforms (COLLADA <unit meter> applied, the
// up axis left as written, the ROS convention), then multiplies each vertex by `scale` (URDF
// <mesh scale>). Throws model::ModelError "<path>: <reason>" when the file is missing, cannot be
// parsed or holds no triangle.
TriangleMesh loadMesh(const std::string& path, const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());

// 64-bit FNV-1a of the file's bytes, for caches keyed by mesh content. Throws like loadMesh.
std::uint64_t fileContentHash(const std::string& path);

// Convex hull of a point set (incremental on points joggled by 1e-7 of the set's size, so coplanar
// mesh faces cannot break it; corners reported with their original coordinates). Sets flatter than
// 1e-6 of their size (collinear, coplanar) give volume 0 and all their points as `vertices`.
struct ConvexHull {
  std::vector<Eigen::Vector3d> vertices;      // the hull's corner points
  std::vector<std::array<int, 3>> triangles;  // outward facing, indices into vertices
  double volume = 0.0;                        // [m³]
};
ConvexHull convexHull(const std::vector<Eigen::Vector3d>& points);

}  // namespace capstack::mesh
