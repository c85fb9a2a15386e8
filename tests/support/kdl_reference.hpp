#pragma once
// An independent kinematics reference for tests: urdfdom -> KDL::Tree built here (the way
// kdl_parser does it), not through capstack's own model.
#include <kdl/chain.hpp>
#include <kdl/tree.hpp>
#include <urdf_parser/urdf_parser.h>

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

namespace capstack::test {

inline KDL::Frame toKdl(const urdf::Pose& p) {
  return KDL::Frame(KDL::Rotation::Quaternion(p.rotation.x, p.rotation.y, p.rotation.z, p.rotation.w),
                    KDL::Vector(p.position.x, p.position.y, p.position.z));
}

inline void addChildren(KDL::Tree& tree, const urdf::LinkConstSharedPtr& link) {
  for (const urdf::LinkSharedPtr& child : link->child_links) {
    const urdf::JointSharedPtr& j = child->parent_joint;
    const KDL::Frame F = toKdl(j->parent_to_joint_origin_transform);
    KDL::Vector axis(j->axis.x, j->axis.y, j->axis.z);
    axis.Normalize();
    KDL::Joint kj(j->name, KDL::Joint::None);
    if (j->type == urdf::Joint::REVOLUTE || j->type == urdf::Joint::CONTINUOUS)
      kj = KDL::Joint(j->name, F.p, F.M * axis, KDL::Joint::RotAxis);
    else if (j->type == urdf::Joint::PRISMATIC)
      kj = KDL::Joint(j->name, F.p, F.M * axis, KDL::Joint::TransAxis);
    tree.addSegment(KDL::Segment(child->name, kj, F), link->name);
    addChildren(tree, child);
  }
}

inline KDL::Chain kdlChain(const std::string& urdf_path, const std::string& root, const std::string& tip) {
  std::ifstream in(urdf_path);
  std::stringstream ss;
  ss << in.rdbuf();
  const urdf::ModelInterfaceSharedPtr model = urdf::parseURDF(ss.str());
  if (!model) throw std::runtime_error("urdfdom failed on " + urdf_path);
  KDL::Tree tree(model->getRoot()->name);
  addChildren(tree, model->getRoot());
  KDL::Chain chain;
  if (!tree.getChain(root, tip, chain)) throw std::runtime_error("no KDL chain " + root + " -> " + tip);
  return chain;
}

}  // namespace capstack::test
