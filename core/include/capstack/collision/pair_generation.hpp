#pragma once
// Disabled collision pairs derived the way MoveIt's setup assistant does, on capstack's capsules,
// and the check for pairs already inside d_s at the home configuration.
//
// A link pair (both links carrying capsules, on different rigid bodies) is disabled as
//   "Adjacent": the bodies are joined by one movable joint (through bodies without capsules);
//   "Default":  its capsules are closer than home_distance at `home`;
//   "Always":   in collision (capsules overlap) in at least always_share of the random samples;
//   "Never":    never in collision in `samples` random configurations (uniform in the joint limits,
//               ±π for unbounded joints). With few samples rare contacts can be missed: "Never"
//               pairs are an optimisation, and a generated SRDF is meant for review.
// Pairs on one rigid body are left out (capstack never checks them).

#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>

#include <string>
#include <vector>

namespace capstack::collision {

struct PairGenerationOptions {
  int samples = 10000;
  double always_share = 0.95;
  double home_distance = 0.03;  // [m], e.g. the self-collision d_s
  unsigned seed = 1;
};

std::vector<LinkPair> generateDisabledPairs(const model::RobotModel& model, const std::vector<LinkCapsule>& capsules,
                                            const Eigen::VectorXd& home, const PairGenerationOptions& options = {});

// An SRDF document with one <disable_collisions> per pair.
std::string srdfWithDisabledPairs(const std::string& robot_name, const std::vector<LinkPair>& pairs);

// Enabled capsule pairs (not on one body, not adjacent, not disabled) whose distance at `home` is
// below d_s: "<capsule>|<capsule>" with the distance.
struct PairAtHome {
  std::string name;
  double distance = 0.0;  // [m], negative when overlapping
};
std::vector<PairAtHome> pairsInsideAtHome(const model::RobotModel& model, const std::vector<LinkCapsule>& capsules,
                                          const std::vector<LinkPair>& disabled, const Eigen::VectorXd& home, double d_s);

}  // namespace capstack::collision
