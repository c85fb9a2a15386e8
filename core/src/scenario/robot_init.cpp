#include "capstack/scenario/robot_init.hpp"

#include "capstack/collision/srdf.hpp"
#include "capstack/kinematics/kinematics.hpp"

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>

namespace capstack::scenario {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const model::Joint* parentJoint(const model::RobotModel& m, int link) {
  const int j = m.links[static_cast<std::size_t>(link)].parent_joint;
  return j >= 0 ? &m.joints[static_cast<std::size_t>(j)] : nullptr;
}

int parentLink(const model::RobotModel& m, int link) {
  const model::Joint* j = parentJoint(m, link);
  return j ? j->parent_link : -1;
}

int movingJoints(const model::RobotModel& m, int link) { return static_cast<int>(m.support[static_cast<std::size_t>(link)].size()); }

bool isAncestor(const model::RobotModel& m, int ancestor, int link) {
  for (int l = parentLink(m, link); l >= 0; l = parentLink(m, l))
    if (l == ancestor) return true;
  return false;
}

int commonAncestor(const model::RobotModel& m, int a, int b) {
  std::set<int> up;
  for (int l = a; l >= 0; l = parentLink(m, l)) up.insert(l);
  for (int l = b; l >= 0; l = parentLink(m, l))
    if (up.count(l) != 0) return l;
  return 0;
}

std::string pathFor(const std::string& file, const std::string& dir) {
  const fs::path abs = fs::absolute(file).lexically_normal();
  if (dir.empty()) return abs.string();
  // Relative when the file is near the scenario (at most two folders up), else absolute.
  const fs::path rel = abs.lexically_relative(fs::absolute(dir).lexically_normal());
  int up = 0;
  for (const auto& part : rel) up += part == ".." ? 1 : 0;
  return rel.empty() || up > 2 ? abs.string() : rel.string();
}

}  // namespace

std::vector<ChainTip> detectChainTips(const model::RobotModel& m) {
  const int n = static_cast<int>(m.links.size());
  // Per link: child links, and whether its sub-tree (its own parent joint included) articulates.
  std::vector<std::vector<int>> children(static_cast<std::size_t>(n));
  std::vector<bool> articulated(static_cast<std::size_t>(n), false);
  for (int l = n - 1; l >= 0; --l) {  // topological order: children after parents
    const model::Joint* j = parentJoint(m, l);
    if (j && j->type != model::JointType::Fixed) articulated[static_cast<std::size_t>(l)] = true;
    for (const int c : children[static_cast<std::size_t>(l)])
      if (articulated[static_cast<std::size_t>(c)]) articulated[static_cast<std::size_t>(l)] = true;
    if (j) children[static_cast<std::size_t>(j->parent_link)].push_back(l);
  }
  auto branching = [&](int l) {
    int k = 0;
    for (const int c : children[static_cast<std::size_t>(l)]) k += articulated[static_cast<std::size_t>(c)] ? 1 : 0;
    return k >= 2;
  };
  // Leaf -> tip, then group by the moving joints of the chain.
  std::map<std::vector<int>, std::vector<int>> by_chain;
  for (int leaf = 0; leaf < n; ++leaf) {
    if (!children[static_cast<std::size_t>(leaf)].empty()) continue;
    int tip = leaf;
    for (int l = parentLink(m, leaf); l >= 0; l = parentLink(m, l)) {
      if (!branching(l)) continue;
      const int below = movingJoints(m, tip) - movingJoints(m, l);
      if (below >= movingJoints(m, l)) break;
      tip = l;
    }
    by_chain[m.support[static_cast<std::size_t>(tip)]].push_back(tip);
  }
  std::vector<int> tips;
  for (const auto& [chain, links] : by_chain) {
    if (chain.empty()) continue;
    int tip = links.front();  // several leaves on the same moving joints meet at their common link
    for (const int l : links) tip = commonAncestor(m, tip, l);
    tips.push_back(tip);
  }
  int longest = 0;
  for (const int t : tips) longest = std::max(longest, movingJoints(m, t));
  std::vector<ChainTip> out;
  std::sort(tips.begin(), tips.end());
  tips.erase(std::unique(tips.begin(), tips.end()), tips.end());
  for (const int t : tips) {
    if (2 * movingJoints(m, t) < longest) continue;
    bool ancestor = false;
    for (const int o : tips) ancestor = ancestor || (o != t && isAncestor(m, t, o) && 2 * movingJoints(m, o) >= longest);
    if (!ancestor) out.push_back({m.links[static_cast<std::size_t>(t)].name, movingJoints(m, t)});
  }
  return out;
}

SkeletonMapping mapSkeletonOntoChains(const model::RobotModel& m, const std::vector<std::string>& tip_names, const Eigen::VectorXd& q) {
  SkeletonMapping r;
  std::vector<int> tips;
  for (const auto& t : tip_names)
    if (const int l = m.linkIndex(t); l >= 0) tips.push_back(l);
  if (tips.size() < 2) {
    r.reason = "the robot has " + std::to_string(tips.size()) + " chain tip(s); a skeleton needs two arms";
    return r;
  }
  int best_a = -1, best_b = -1, best_torso = -1, best = 0;
  for (std::size_t i = 0; i < tips.size(); ++i)
    for (std::size_t k = i + 1; k < tips.size(); ++k) {
      const int torso = commonAncestor(m, tips[i], tips[k]);
      const int shorter = std::min(movingJoints(m, tips[i]), movingJoints(m, tips[k])) - movingJoints(m, torso);
      if (shorter > best) {
        best = shorter;
        best_a = tips[i];
        best_b = tips[k];
        best_torso = torso;
      }
    }
  if (best < 3) {
    r.reason = "no two chain tips split into arms of at least 3 joints each";
    return r;
  }
  kinematics::KinematicsData kin(m);
  kinematics::forwardKinematics(m, kin, q);
  const Eigen::Isometry3d& X_WT = kin.X_WL[static_cast<std::size_t>(best_torso)];
  auto side = [&](int tip) { return (X_WT.inverse() * kin.X_WL[static_cast<std::size_t>(tip)].translation()).y(); };
  const double ya = side(best_a), yb = side(best_b);
  if (std::abs(ya - yb) < 0.01) {
    r.reason = "the arms ending at '" + m.links[static_cast<std::size_t>(best_a)].name + "' and '" +
               m.links[static_cast<std::size_t>(best_b)].name + "' are not left and right of their common link";
    return r;
  }
  const int left = ya > yb ? best_a : best_b, right = ya > yb ? best_b : best_a;
  const int base = movingJoints(m, best_torso);
  auto arm = [&](int tip) {
    const auto& sup = m.support[static_cast<std::size_t>(tip)];
    const std::vector<int> own(sup.begin() + base, sup.end());
    auto child = [&](int joint) { return m.links[static_cast<std::size_t>(m.joints[static_cast<std::size_t>(joint)].child_link)].name; };
    return retargeting::RobotArmLinks{child(own.front()), child(own[own.size() / 2]), child(own.back())};
  };
  retargeting::RetargetConfig c;
  c.torso_link = m.links[static_cast<std::size_t>(best_torso)].name;
  c.head_link = m.linkIndex(c.head_link) >= 0 ? c.head_link : c.torso_link;
  c.left = arm(left);
  c.right = arm(right);
  r.links = c;
  r.left_tip = m.links[static_cast<std::size_t>(left)].name;
  r.right_tip = m.links[static_cast<std::size_t>(right)].name;
  return r;
}

model::PackageMap packagesFromSearchPath(const std::vector<std::string>& dirs, model::PackageMap packages) {
  for (const auto& d : dirs) {
    std::error_code ec;
    const fs::path dir = fs::absolute(d, ec).lexically_normal();
    if (ec || !fs::is_directory(dir, ec)) continue;
    const std::string own = (dir.filename().empty() ? dir.parent_path() : dir).filename().string();
    packages.emplace(own, dir.string());
    for (const auto& e : fs::directory_iterator(dir, ec))
      if (e.is_directory(ec)) packages.emplace(e.path().filename().string(), e.path().string());
  }
  return packages;
}

InitResult initScenario(const std::string& urdf_path, const InitOptions& o) {
  InitResult r;
  const model::PackageMap packages = packagesFromSearchPath(o.package_path, o.packages);
  const model::RobotModel m = model::loadUrdfFile(urdf_path, packages);
  collision::SrdfSemantics srdf;
  if (!o.srdf.empty()) srdf = collision::loadSrdfSemantics(o.srdf);

  // Home: the chosen (or first) group_state, restricted to the model's independent joints.
  json home = json::object();
  r.home_from = "neutral (0 clamped into the limits)";
  const collision::SrdfGroupState* state = nullptr;
  for (const auto& g : srdf.group_states)
    if (o.group_state.empty() || g.name == o.group_state) {
      state = &g;
      break;
    }
  if (!o.group_state.empty() && state == nullptr) {
    std::string names;
    for (const auto& g : srdf.group_states) names += (names.empty() ? "" : ", ") + g.name;
    throw model::ModelError("--group-state: no group_state '" + o.group_state + "' in " + (o.srdf.empty() ? "(no --srdf)" : o.srdf) +
                            (names.empty() ? "" : " (" + names + ")"));
  }
  if (state) {
    r.home_from = "SRDF group_state '" + state->name + "'";
    for (const auto& [joint, value] : state->joints) {
      const int i = m.qIndex(joint);
      if (i < 0) {
        r.notes.push_back("group_state '" + state->name + "': joint '" + joint + "' is not an independent joint of the URDF, skipped");
        continue;
      }
      home[joint] = std::clamp(value, m.q_lower[i], m.q_upper[i]);
    }
  }

  // Tips: --tips, else the SRDF's end effectors, else detected.
  if (!o.tips.empty()) {
    r.tips_from = "--tips";
    for (const auto& t : o.tips) {
      const int l = m.linkIndex(t);
      if (l < 0) throw model::ModelError("--tips: unknown link '" + t + "' in " + urdf_path);
      if (m.support[static_cast<std::size_t>(l)].empty()) throw model::ModelError("--tips: link '" + t + "' is moved by no joint");
      r.tips.push_back(t);
    }
  } else if (!srdf.end_effector_links.empty()) {
    r.tips_from = "SRDF end_effector";
    for (const auto& t : srdf.end_effector_links)
      if (m.linkIndex(t) >= 0 && !m.support[static_cast<std::size_t>(m.linkIndex(t))].empty()) r.tips.push_back(t);
  }
  if (r.tips.empty()) {
    r.tips_from = "detected";
    for (const auto& t : detectChainTips(m)) r.tips.push_back(t.link);
  }

  json robot{{"urdf", pathFor(urdf_path, o.scenario_dir)}};
  if (!o.capsules.empty()) robot["capsules"] = pathFor(o.capsules, o.scenario_dir);
  if (!o.srdf.empty()) robot["srdf"] = pathFor(o.srdf, o.scenario_dir);
  else robot["generate_pairs"] = true;
  if (!o.packages.empty()) {
    json p = json::object();
    for (const auto& [name, dir] : o.packages) p[name] = pathFor(dir, o.scenario_dir);
    robot["packages"] = p;
  }
  if (!o.package_path.empty()) {
    json p = json::array();
    for (const auto& dir : o.package_path) p.push_back(pathFor(dir, o.scenario_dir));
    robot["package_path"] = p;
  }

  Eigen::VectorXd q = m.neutralConfiguration();
  for (const auto& [joint, value] : home.items()) q[m.qIndex(joint)] = value.get<double>();
  const SkeletonMapping sk = mapSkeletonOntoChains(m, r.tips, q);

  json stack = json::array();
  stack.push_back(json::array({{{"name", "joint_limits"}, {"type", "joint_limits"}, {"gain", 1}}}));
  stack.push_back(json::array({{{"name", "collision"}, {"type", "collision"}}}));
  if (sk.links) {
    const auto& c = *sk.links;
    stack.push_back(json::array({{{"name", "skeleton"}, {"type", "multi_point"}, {"gain", 10}, {"max_speed", 2.0},
                                  {"points", {{{"name", "left_elbow"}, {"link", c.left.elbow}, {"weight", 0.3}},
                                              {{"name", "left_wrist"}, {"link", c.left.wrist}},
                                              {{"name", "right_elbow"}, {"link", c.right.elbow}, {"weight", 0.3}},
                                              {{"name", "right_wrist"}, {"link", c.right.wrist}}}}}}));
  }
  json poses = json::array();
  for (const auto& t : r.tips) poses.push_back({{"name", t}, {"type", "pose"}, {"link", t}, {"gain", 10}, {"damping", 0.05}});
  if (!poses.empty()) stack.push_back(poses);
  stack.push_back(json::array({{{"name", "posture"}, {"type", "posture"}, {"gain", 1}, {"reference", "home"}}}));

  r.scenario = {{"format", "capstack.scenario/1"},
                {"name", m.name},
                {"robot", robot},
                {"collision", {{"self", {{"d_s", 0.03}, {"d_i", 0.12}, {"epsilon", 0.5}}},
                               {"objects", {{"d_s", 0.10}, {"d_i", 0.25}, {"epsilon", 1.0}}},
                               {"object_capacity", 8}}},
                {"home", home},
                {"stack", stack}};
  if (sk.links) {
    const auto& c = *sk.links;
    auto arm = [](const retargeting::RobotArmLinks& a) { return json{{"shoulder", a.shoulder}, {"elbow", a.elbow}, {"wrist", a.wrist}}; };
    r.scenario["skeleton"] = {{"task", "skeleton"},
                              {"yield", {sk.left_tip, sk.right_tip}},
                              {"links", {{"torso", c.torso_link}, {"head", c.head_link}, {"left", arm(c.left)}, {"right", arm(c.right)}}}};
  }  // else no section: the loader disables it, saying why
  return r;
}

}  // namespace capstack::scenario
