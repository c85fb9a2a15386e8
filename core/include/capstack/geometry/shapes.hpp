// Geometric primitives used for collision geometry. Plain value types, SI units (m).
// Sphere, Box, Capsule and Cylinder are described in their own frame S (URDF/FCL conventions);
// where they are in the world is given separately by a pose X_WS.
#pragma once

#include <Eigen/Core>
#include <variant>

namespace capstack::geometry {

// Ball of `radius` centred at the origin of S. radius >= 0.
struct Sphere {
  double radius = 0.0;
};

// Axis-aligned box centred at the origin of S; `size` holds the FULL side lengths along Sx, Sy,
// Sz (URDF <box size>, fcl::Box). All components >= 0.
struct Box {
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
};

// Capsule centred at the origin of S with its centre segment along Sz, from -length/2 to
// +length/2 (fcl::Capsule(radius, lz)). radius >= 0, length >= 0.
struct Capsule {
  double radius = 0.0;
  double length = 0.0;
};

// Cylinder centred at the origin of S with its axis along Sz, from -length/2 to +length/2 (URDF).
// Only used as an input to capsule fitting.
struct Cylinder {
  double radius = 0.0;
  double length = 0.0;
};

// A shape an external object can have for distance queries against a capsule.
using Shape = std::variant<Sphere, Box, Capsule>;

// A capsule given by its centre segment [p0, p1] and radius, expressed in some frame F (the
// frame is the caller's: link frame L after fitting, world W for distance queries). This is the
// form the distance kernels consume. p0 == p1 is allowed (a sphere). radius >= 0.
struct CapsuleSegment {
  Eigen::Vector3d p0 = Eigen::Vector3d::Zero();
  Eigen::Vector3d p1 = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

}  // namespace capstack::geometry
