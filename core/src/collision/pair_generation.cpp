#include "capstack/collision/pair_generation.hpp"

#include "capstack/geometry/segment_distance.hpp"
#include "capstack/kinematics/kinematics.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <random>
#include <set>

namespace capstack::collision {
namespace {

// Rigid body of every link (links joined by fixed joints share one) and each body's parent body.
struct Bodies {
  std::vector<int> of_link;
  std::vector<int> parent;  // by body (a link index), -1 for the root body
};

Bodies bodies(const model::RobotModel& m) {
  Bodies b;
  b.of_link.assign(m.links.size(), 0);
  b.parent.assign(m.links.size(), -1);
  for (std::size_t li = 1; li < m.links.size(); ++li) {
    const model::Joint& j = m.joints[static_cast<std::size_t>(m.links[li].parent_joint)];
    const int up = b.of_link[static_cast<std::size_t>(j.parent_link)];
    if (j.type == model::JointType::Fixed) {
      b.of_link[li] = up;
    } else {
      b.of_link[li] = static_cast<int>(li);
      b.parent[li] = up;
    }
  }
  return b;
}

struct CapsuleDistances {
  const model::RobotModel& model;
  const std::vector<LinkCapsule>& capsules;
  kinematics::KinematicsData kin;
  std::vector<Eigen::Vector3d> a_W, b_W;

  CapsuleDistances(const model::RobotModel& m, const std::vector<LinkCapsule>& c)
      : model(m), capsules(c), kin(m), a_W(c.size()), b_W(c.size()) {}

  void at(const Eigen::VectorXd& q) {
    kinematics::forwardKinematics(model, kin, q);
    for (std::size_t i = 0; i < capsules.size(); ++i) {
      const Eigen::Isometry3d& X = kin.X_WL[static_cast<std::size_t>(capsules[i].link)];
      a_W[i] = X * capsules[i].a_L;
      b_W[i] = X * capsules[i].b_L;
    }
  }
  double distance(std::size_t i, std::size_t j) const {
    const auto cp = geometry::closest_points_segment_segment(a_W[i].data(), b_W[i].data(), a_W[j].data(), b_W[j].data());
    return cp.distance - capsules[i].radius - capsules[j].radius;
  }
};

std::string linkName(const model::RobotModel& m, int l) { return m.links[static_cast<std::size_t>(l)].name; }

}  // namespace

std::vector<LinkPair> generateDisabledPairs(const model::RobotModel& model, const std::vector<LinkCapsule>& capsules,
                                            const Eigen::VectorXd& home, const PairGenerationOptions& options) {
  const Bodies b = bodies(model);
  std::set<int> with_capsules;
  for (const LinkCapsule& c : capsules) with_capsules.insert(b.of_link[static_cast<std::size_t>(c.link)]);
  // The nearest ancestor body that carries capsules (MoveIt's adjacency skips links without geometry).
  auto parentWithCapsules = [&](int body) {
    int p = b.parent[static_cast<std::size_t>(body)];
    while (p >= 0 && with_capsules.count(p) == 0) p = b.parent[static_cast<std::size_t>(p)];
    return p;
  };

  // Link pairs to decide, with the capsule pairs that make them up.
  std::map<std::pair<int, int>, std::vector<std::pair<std::size_t, std::size_t>>> link_pairs;
  for (std::size_t i = 0; i < capsules.size(); ++i)
    for (std::size_t j = i + 1; j < capsules.size(); ++j) {
      const int la = capsules[i].link, lb = capsules[j].link;
      if (b.of_link[static_cast<std::size_t>(la)] == b.of_link[static_cast<std::size_t>(lb)]) continue;
      link_pairs[{std::min(la, lb), std::max(la, lb)}].push_back({i, j});
    }

  CapsuleDistances dist(model, capsules);
  auto linkDistance = [&](const std::vector<std::pair<std::size_t, std::size_t>>& cps) {
    double d = std::numeric_limits<double>::infinity();
    for (const auto& [i, j] : cps) d = std::min(d, dist.distance(i, j));
    return d;
  };

  std::vector<LinkPair> out;
  std::map<std::pair<int, int>, int> hits;
  std::vector<std::pair<int, int>> open;
  dist.at(home);
  for (const auto& [lp, cps] : link_pairs) {
    const int ba = b.of_link[static_cast<std::size_t>(lp.first)], bb = b.of_link[static_cast<std::size_t>(lp.second)];
    if (parentWithCapsules(ba) == bb || parentWithCapsules(bb) == ba) {
      out.push_back({linkName(model, lp.first), linkName(model, lp.second), "Adjacent"});
    } else if (linkDistance(cps) < options.home_distance) {
      out.push_back({linkName(model, lp.first), linkName(model, lp.second), "Default"});
    } else {
      open.push_back(lp);
      hits[lp] = 0;
    }
  }

  std::mt19937 rng(options.seed);
  Eigen::VectorXd q(model.nq);
  for (int s = 0; s < options.samples; ++s) {
    for (int i = 0; i < model.nq; ++i) {
      const double lo = std::isfinite(model.q_lower[i]) ? model.q_lower[i] : -std::numbers::pi;
      const double hi = std::isfinite(model.q_upper[i]) ? model.q_upper[i] : std::numbers::pi;
      q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
    }
    dist.at(q);
    for (const auto& lp : open)
      if (linkDistance(link_pairs[lp]) < 0.0) ++hits[lp];
  }
  for (const auto& lp : open) {
    const int h = hits[lp];
    if (h == 0) out.push_back({linkName(model, lp.first), linkName(model, lp.second), "Never"});
    else if (h >= options.always_share * options.samples) out.push_back({linkName(model, lp.first), linkName(model, lp.second), "Always"});
  }
  return out;
}

std::string srdfWithDisabledPairs(const std::string& robot_name, const std::vector<LinkPair>& pairs) {
  std::string s = "<?xml version=\"1.0\"?>\n<!-- Disabled collision pairs generated by capstack-fit; review before use. -->\n<robot name=\"" +
                  robot_name + "\">\n";
  for (const LinkPair& p : pairs)
    s += "  <disable_collisions link1=\"" + p.link1 + "\" link2=\"" + p.link2 + "\" reason=\"" + p.reason + "\"/>\n";
  return s + "</robot>\n";
}

std::vector<PairAtHome> pairsInsideAtHome(const model::RobotModel& model, const std::vector<LinkCapsule>& capsules,
                                          const std::vector<LinkPair>& disabled, const Eigen::VectorXd& home, double d_s) {
  const Bodies b = bodies(model);
  std::set<std::pair<int, int>> off;
  for (const LinkPair& p : disabled) {
    const int l1 = model.linkIndex(p.link1), l2 = model.linkIndex(p.link2);
    if (l1 >= 0 && l2 >= 0) off.insert({std::min(l1, l2), std::max(l1, l2)});
  }
  CapsuleDistances dist(model, capsules);
  dist.at(home);
  std::vector<PairAtHome> out;
  for (std::size_t i = 0; i < capsules.size(); ++i)
    for (std::size_t j = i + 1; j < capsules.size(); ++j) {
      const int la = capsules[i].link, lb = capsules[j].link;
      const int ba = b.of_link[static_cast<std::size_t>(la)], bb = b.of_link[static_cast<std::size_t>(lb)];
      // The same exclusions as CollisionMatrix: one body, bodies one movable joint apart, disabled.
      if (ba == bb || b.parent[static_cast<std::size_t>(ba)] == bb || b.parent[static_cast<std::size_t>(bb)] == ba) continue;
      if (off.count({std::min(la, lb), std::max(la, lb)}) != 0) continue;
      const double d = dist.distance(i, j);
      if (d < d_s) out.push_back({capsules[i].name + "|" + capsules[j].name, d});
    }
  return out;
}

}  // namespace capstack::collision
