// Capsules that cover (contain) a primitive shape, for building a capsule decomposition of a
// robot from its URDF collision geometry. Every fit is conservative: the returned capsule
// contains the whole shape (up to floating-point rounding, ~1e-15 relative).
//
// Box and cylinder are both handled as a "prism" with axial half-length H and cross-section
// radius rho (farthest cross-section point from the axis: half-diagonal of the box's two other
// sides, or the cylinder radius). The capsule keeps that axis. Covering the prism's extreme
// points needs (H - h)^2 + rho^2 <= R^2 with h the capsule's half segment length and R >= rho
// its radius, so there is a one-parameter family of covering capsules:
//   kTightRadius: R = rho, h = H (segment = full axis; ends bulge out by rho).
//   kMinVolume:   the member of the family with the least volume (default): a slightly larger
//                 radius buys much shorter end caps. Found by a deterministic 1-D search.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "capstack/geometry/shapes.hpp"

namespace capstack::geometry {

enum class CapsuleFitObjective { kMinVolume, kTightRadius };

// Each overload: shape given in its frame S, X_LS = pose of S in the link frame L. Returns the
// capsule (centre segment end points + radius) in L. Preconditions: non-negative dimensions.

// Sphere -> zero-length segment at the centre, same radius (exact).
CapsuleSegment fit_capsule(const Sphere& sphere, const Eigen::Isometry3d& X_LS);

// Box -> capsule along the box's longest axis (ties: x before y before z).
CapsuleSegment fit_capsule(const Box& box, const Eigen::Isometry3d& X_LS,
                           CapsuleFitObjective objective = CapsuleFitObjective::kMinVolume);

// Cylinder (axis Sz) -> capsule along Sz.
CapsuleSegment fit_capsule(const Cylinder& cylinder, const Eigen::Isometry3d& X_LS,
                           CapsuleFitObjective objective = CapsuleFitObjective::kMinVolume);

// Capsule (axis Sz) -> the same capsule expressed in L (exact).
CapsuleSegment fit_capsule(const Capsule& capsule, const Eigen::Isometry3d& X_LS);

// Volume of a capsule (m^3), for reporting and tests.
double capsule_volume(double radius, double segment_length);

}  // namespace capstack::geometry
