#pragma once
// Covering capsules for meshes: every vertex of the mesh (hence, capsules being convex, every
// triangle) lies inside the capsules fitted to it.
//
// One capsule: for an axis direction u the capsule's line passes through the centre of the minimal
// enclosing circle of the points projected along u; for a radius R the shortest covering segment
// follows in closed form (point i at axial t_i, radial r_i needs the segment to reach
// t_i ± sqrt(R² − r_i²)), and R is the 1-D minimiser of the volume. u is searched locally (pattern
// search) from the three principal axes of the points; only the convex hull's corners matter.
//
// Splitting: when the capsules' volume exceeds split_ratio × the mesh's convex-hull volume, the
// part that wastes most (capsule volume − its own hull volume) is cut across its capsule's axis
// (triangles by centroid, so each triangle stays whole in one part) at the best of several cut
// positions; the cut is kept when it removes at least min_gain of that part's capsule volume.
// Repeated until max_capsules parts, the ratio is met, or no cut gains enough.

#include "capstack/geometry/shapes.hpp"
#include "capstack/mesh/triangle_mesh.hpp"

#include <vector>

namespace capstack::fitting {

struct FitOptions {
  int max_capsules = 3;      // per collision element, >= 1
  double split_ratio = 1.6;  // split while Σ capsule volume > split_ratio × hull volume
  double min_gain = 0.15;    // a cut must remove this share of the part's capsule volume
};

struct MeshFit {
  std::vector<geometry::CapsuleSegment> capsules;  // in the mesh frame
  double capsule_volume = 0.0;                     // Σ of the capsules' volumes [m³] (overlaps counted twice)
  double hull_volume = 0.0;                        // convex hull of the mesh [m³]
};

// The near-minimal-volume capsule containing every point (radius inflated to the exact farthest
// distance, so containment holds up to rounding). Empty input gives a zero capsule.
geometry::CapsuleSegment coveringCapsule(const std::vector<Eigen::Vector3d>& points);

MeshFit fitMesh(const mesh::TriangleMesh& mesh, const FitOptions& options = {});

// Distance from p to the capsule's surface, negative inside.
double capsuleSignedDistance(const geometry::CapsuleSegment& c, const Eigen::Vector3d& p);

}  // namespace capstack::fitting
