#include "capstack/model/urdf_dynamics.hpp"

#include <urdf_parser/urdf_parser.h>

#include <cmath>
#include <fstream>
#include <sstream>

namespace capstack::model {

RobotDynamics parseUrdfDynamics(const std::string& xml, const RobotModel& model, const std::string& source) {
  const urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(xml);
  if (!urdf_model) throw ModelError(source + ": urdfdom rejected the description");
  RobotDynamics d;
  d.links.resize(model.links.size());
  d.joints.resize(model.joints.size());
  for (std::size_t i = 0; i < model.links.size(); ++i) {
    const urdf::LinkConstSharedPtr l = urdf_model->getLink(model.links[i].name);
    if (!l) throw ModelError(source + ": no link '" + model.links[i].name + "' (not the URDF of this model)");
    if (!l->inertial) continue;
    const urdf::Inertial& in = *l->inertial;
    LinkInertial& li = d.links[i];
    li.present = true;
    li.mass = in.mass;
    const auto& p = in.origin.position;
    const auto& r = in.origin.rotation;
    li.X_LI.translation() = Eigen::Vector3d(p.x, p.y, p.z);
    li.X_LI.linear() = Eigen::Quaterniond(r.w, r.x, r.y, r.z).normalized().toRotationMatrix();
    li.inertia << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    if (!(li.mass >= 0.0) || !li.inertia.allFinite() || !li.X_LI.matrix().allFinite())
      throw ModelError(source + ": link '" + l->name + "': mass must be >= 0 and the inertial finite");
    if (in.ixx < 0.0 || in.iyy < 0.0 || in.izz < 0.0)
      throw ModelError(source + ": link '" + l->name + "': negative principal moment of inertia");
  }
  for (std::size_t i = 0; i < model.joints.size(); ++i) {
    const urdf::JointConstSharedPtr j = urdf_model->getJoint(model.joints[i].name);
    if (!j) throw ModelError(source + ": no joint '" + model.joints[i].name + "' (not the URDF of this model)");
    JointDynamics& jd = d.joints[i];
    if (j->limits && j->limits->effort > 0.0) jd.effort = j->limits->effort;
    if (j->limits && j->limits->effort < 0.0) throw ModelError(source + ": joint '" + j->name + "': negative effort limit");
    if (j->dynamics) {
      jd.damping = j->dynamics->damping;
      jd.friction = j->dynamics->friction;
      if (!(jd.damping >= 0.0) || !(jd.friction >= 0.0))
        throw ModelError(source + ": joint '" + j->name + "': damping and friction must be >= 0");
    }
  }
  return d;
}

RobotDynamics loadUrdfDynamics(const RobotModel& model) {
  std::ifstream in(model.source, std::ios::binary);
  if (!in) throw ModelError(model.source + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return parseUrdfDynamics(text.str(), model, model.source);
}

}  // namespace capstack::model
