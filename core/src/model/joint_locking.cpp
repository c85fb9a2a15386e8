#include "capstack/model/joint_locking.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <vector>

namespace capstack::model {

void lockJoints(RobotModel& model, const std::map<std::string, double>& values) {
  std::map<int, double> locked;  // old q index -> value
  for (const auto& [name, value] : values) {
    const int ji = model.jointIndex(name);
    if (ji < 0) throw ModelError(model.source + ": locked joint '" + name + "' is not in the model");
    const Joint& j = model.joints[static_cast<std::size_t>(ji)];
    if (j.type == JointType::Fixed) throw ModelError(model.source + ": locked joint '" + name + "' is already fixed");
    if (j.is_mimic) throw ModelError(model.source + ": locked joint '" + name + "' is a mimic joint (lock its master)");
    const int q = j.q_index;
    if (!std::isfinite(value) || value < model.q_lower[q] - 1e-9 || value > model.q_upper[q] + 1e-9)
      throw ModelError(model.source + ": locked joint '" + name + "': value " + std::to_string(value) + " outside its limits");
    locked[q] = value;
  }
  if (locked.empty()) return;
  for (Joint& j : model.joints) {
    if (j.type == JointType::Fixed || locked.count(j.q_index) == 0) continue;
    const double value = j.multiplier * locked[j.q_index] + j.offset;
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    if (j.type == JointType::Prismatic) motion.translation() = value * j.axis;
    else motion.linear() = Eigen::AngleAxisd(value, j.axis).toRotationMatrix();
    j.X_PJ = j.X_PJ * motion;
    j.type = JointType::Fixed;
    j.q_index = -1;
    j.is_mimic = false;
    j.multiplier = 1.0;
    j.offset = 0.0;
  }
  std::vector<int> renumber(static_cast<std::size_t>(model.nq), -1);
  std::vector<int> kept;
  for (int q = 0; q < model.nq; ++q)
    if (locked.count(q) == 0) {
      renumber[static_cast<std::size_t>(q)] = static_cast<int>(kept.size());
      kept.push_back(q);
    }
  for (Joint& j : model.joints)
    if (j.q_index >= 0) j.q_index = renumber[static_cast<std::size_t>(j.q_index)];
  const auto n = static_cast<Eigen::Index>(kept.size());
  std::vector<std::string> names;
  std::vector<int> q_joint;
  Eigen::VectorXd lo(n), hi(n), v(n), a(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const int q = kept[static_cast<std::size_t>(k)];
    names.push_back(model.q_names[static_cast<std::size_t>(q)]);
    q_joint.push_back(model.q_joint[static_cast<std::size_t>(q)]);
    lo[k] = model.q_lower[q];
    hi[k] = model.q_upper[q];
    v[k] = model.v_max[q];
    a[k] = model.a_max[q];
  }
  model.nq = static_cast<int>(n);
  model.q_names = std::move(names);
  model.q_joint = std::move(q_joint);
  model.q_lower = lo;
  model.q_upper = hi;
  model.v_max = v;
  model.a_max = a;
  for (std::size_t li = 1; li < model.links.size(); ++li) {
    const Joint& pj = model.joints[static_cast<std::size_t>(model.links[li].parent_joint)];
    model.support[li] = model.support[static_cast<std::size_t>(pj.parent_link)];
    if (pj.q_index >= 0) model.support[li].push_back(model.links[li].parent_joint);
  }
}

}  // namespace capstack::model
