#pragma once
// Skeleton teleoperation on the control thread: turns skeleton_frame commands into targets of the
// scenario's multi-point task (and optionally a gaze task) through core's Retargeter. Runs in the
// command-application step between ticks (the JSON parse happened on the network thread); the
// conversion and retargeting of a frame take microseconds and allocate nothing.

#include "protocol/command.hpp"
#include "state/snapshot.hpp"

#include "capstack/controller/controller.hpp"
#include "capstack/retargeting/retargeter.hpp"
#include "capstack/scenario/skeleton_setup.hpp"

#include <nlohmann/json.hpp>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace capstack::server {

// A rejected skeleton command: protocol error code and message.
struct SkeletonError {
  std::string code, message;
};

class SkeletonDriver {
 public:
  // Throws std::invalid_argument when the setup names unknown links. A disabled setup
  // (setup.enabled false) refuses frames and calibration with "skeleton_disabled".
  // `home`: the configuration "reference": "home" targets are relative to.
  SkeletonDriver(const scenario::SkeletonSetup& setup, const model::RobotModel& model, const Eigen::VectorXd& home);

  // Convert, retarget and apply one frame. `now` [Unix s]. Throws SkeletonError.
  nlohmann::json frame(const protocol::SkeletonFrame& f, double received, double now, controller::Controller& c);
  // "t_pose": the latest frame (at most 2 s old) gives the operator's limb lengths; "median": back
  // to running medians of observed lengths.
  nlohmann::json calibrate(const std::string& mode, double now);
  // New parameters over the current ones; resets the filters (a T-pose calibration is kept).
  nlohmann::json configure(const nlohmann::json& params, const model::RobotModel& model);
  // Drop the skeleton's targets (the end-effector tasks take over where the robot is).
  void clear(controller::Controller& c);

  // Arm ownership: from the first applied frame until skeleton_clear the skeleton stream owns
  // the arms — the multi-point targets stay on while the stream pauses (the watchdog holds the
  // robot), so nothing else may steer the tasks it yields (skeleton.yield) in between.
  bool ownsArms() const { return snap_.frames > 0; }
  bool yields(const std::string& task) const;

  // Per retargeted point with a target: its distance to the target and, when that exceeds
  // kLagDistance, the limiting constraint — an active row of a level above the skeleton task on
  // the point's arm: a collision pair with a link of that arm, else a joint bound of a joint that
  // moves the point (JointLimit within kLimitMargin of that position limit, else its velocity or
  // acceleration bound). Reads the last tick's solution; allocates nothing.
  void lagReport(const controller::Controller& c, SkeletonSnap& s) const;
  static constexpr double kLagDistance = 0.02;  // [m]
  static constexpr double kLimitMargin = 0.05;  // [rad] or [m]

  // Events of the frames applied since the last call (skeleton_rejected, skeleton_dropped,
  // skeleton_recovered), for the loop to broadcast.
  std::vector<nlohmann::json> takeEvents();

  const scenario::SkeletonSetup& setup() const { return setup_; }
  const SkeletonSnap& snap() const { return snap_; }

 private:
  // The end-effector tasks the skeleton yields: with a frame, a task on a hand (a link below an
  // arm's wrist link) gets the point that continues the forearm (wrist target + the hand's length
  // along elbow → wrist), so it agrees with the skeleton's targets and the hand extends the arm
  // like the operator's; without (clear), or for other links, it holds where it is.
  void yieldTasks(controller::Controller& c, const retargeting::RetargetOutput* out) const;
  void resolveArmLinks(const model::RobotModel& model);
  void requireEnabled() const;  // throws SkeletonError "skeleton_disabled" without a retargeter
  void gateEvents(const nlohmann::json& dropped_targets);
  int armOfLink(const model::RobotModel& model, int link) const;

  scenario::SkeletonSetup setup_;
  std::unique_ptr<retargeting::Retargeter> retargeter_;
  kinematics::KinematicsData home_kin_;
  std::optional<retargeting::BodyPose> last_pose_, tpose_;
  double last_received_ = 0.0;
  std::vector<Eigen::Vector3d> points_;  // scratch, reserved to the largest frame
  int wrist_links_[2] = {-1, -1};        // the retargeter's wrist links (left, right)
  int arm_roots_[2] = {-1, -1};          // joint moving each arm's shoulder link: a link is in the arm when it moves it
  SkeletonSnap snap_;
  std::array<retargeting::KeypointState, retargeting::kBodyJointCount> gate_before_{};
  std::vector<nlohmann::json> events_;
};

}  // namespace capstack::server
