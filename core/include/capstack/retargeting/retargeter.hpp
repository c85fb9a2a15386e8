#pragma once
// Skeleton retargeting (thesis ch. 8, "Motion Retargeting"): the operator's elbows and wrists,
// expressed in their torso frame and scaled by the ratio of the robot's limb lengths to theirs,
// become elbow and wrist targets relative to the robot's shoulders.
//
// Human torso frame H: origin between the shoulders, z from the hips' midpoint to it, y towards
// the left shoulder (orthogonalised), x = y × z. Robot torso frame R: the pose of `torso_link`,
// origin between the robot's shoulders. For an arm with shoulder S, elbow E, wrist W:
//   E* = S_R + R_WR · (l_upper,R / l_upper,H) · R_HWᵀ (E − S)
//   W* = E* + R_WR · (l_fore,R / l_fore,H) · R_HWᵀ (W − E)
// (scaling "limb"; "arm" uses one ratio of whole-arm lengths per arm, "none" keeps the operator's
// metres). Every target is kept in the robot's workspace: the elbow inside the sphere of l_upper,R
// around S_R, the wrist inside reach_fraction · (l_upper,R + l_fore,R) around S_R (before and after
// the filter, so the filter's state stays in it too). A wrist pulled in moves the elbow target to
// where the robot's arm, with its own limb lengths and bent in the bending plane, reaches it.
//
// Keypoints pass the OutlierGate first: a target is computed only from points accepted in this
// frame (so a rejected sample never reaches a filter), holds while one of its points is held, and
// is dropped (empty, its filter reset) when one is dropped. Targets pass a One Euro filter and a
// jump limit. Operator lengths come from a T-pose calibration or a running median of accepted
// lengths.
//
// Straight arm: the bending plane of a nearly straight arm is tracker noise, and following it
// would sweep the robot's upper-arm roll. Below a bend of straight_below the forearm's component
// across the upper arm is laid into the last bending plane seen above straight_above (bent
// forwards by default), blending smoothly in between; a bend against that plane is straightened.
// update() allocates nothing (fixed median windows), so it may run on the control thread.

#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/retargeting/body_pose.hpp"
#include "capstack/retargeting/one_euro_filter.hpp"
#include "capstack/retargeting/outlier_gate.hpp"

#include <array>
#include <vector>
#include <optional>
#include <string>

namespace capstack::retargeting {

struct RobotArmLinks {
  std::string shoulder = "arm_left_1_link";  // its origin is the shoulder point
  std::string elbow = "arm_left_4_link";     // its origin is the elbow point
  std::string wrist = "arm_left_7_link";     // its origin is the wrist point
};

enum class Scaling { Limb, Arm, None };
const char* toString(Scaling s);
std::optional<Scaling> scalingFromName(std::string_view name);  // "limb", "arm", "none"

struct RetargetConfig {
  std::string torso_link = "torso_2_link";
  RobotArmLinks left{"arm_left_1_link", "arm_left_4_link", "arm_left_7_link"};
  RobotArmLinks right{"arm_right_1_link", "arm_right_4_link", "arm_right_7_link"};
  std::string head_link = "head_2_link";  // gaze origin
  double min_confidence = 0.5;
  OneEuroParams filter{1.5, 0.5, 1.0};
  double max_jump = 0.15;         // [m] largest target change per frame
  double reach_fraction = 0.97;   // of the robot's arm length
  int median_window = 61;         // frames of observed lengths for the running median (1..1000)
  Scaling scaling = Scaling::Limb;
  double max_velocity = 2.0;      // [m/s] bound of the feed-forward velocity estimates
  GateParams outliers;
  double straight_below = 0.2;    // [rad] elbow bend under which the bending plane is held
  double straight_above = 0.4;    // [rad] bend above which the operator's plane is followed
};

enum class Arm { Left = 0, Right = 1 };

struct ArmTargets {
  std::optional<Eigen::Vector3d> elbow, wrist;  // world frame; empty until first seen
  // Velocity of each target from its last two updates (capture times), for feed-forward; zero
  // after a gap of more than 0.25 s or when the point was held.
  Eigen::Vector3d elbow_velocity = Eigen::Vector3d::Zero(), wrist_velocity = Eigen::Vector3d::Zero();
  bool elbow_clamped = false, wrist_clamped = false;  // the last target was pulled into the workspace
  bool elbow_set = false, wrist_set = false;  // computed from this frame (not held, not dropped)
};

struct RetargetOutput {
  std::array<ArmTargets, 2> arms;          // indexed by Arm
  std::optional<Eigen::Vector3d> gaze;     // a point 1 m ahead along the operator's head direction
  // false: a torso point was not accepted in this frame (or the torso is degenerate); no target
  // was computed (targets hold, or are dropped with a dropped torso point).
  bool torso_valid = false;
  // Maps the operator's canonical points into the robot's world, unscaled, with the operator's
  // torso frame laid onto the robot's (shoulder midpoints coincide); from the last valid torso.
  Eigen::Isometry3d X_WH = Eigen::Isometry3d::Identity();
};

class Retargeter {
 public:
  // Reads the robot's limb lengths at the model's neutral configuration. Throws
  // std::invalid_argument for an unknown link.
  Retargeter(const model::RobotModel& model, RetargetConfig config = {});

  // One skeleton frame; `kin` is the robot's current kinematics (for its torso and shoulders).
  const RetargetOutput& update(const BodyPose& pose, const kinematics::KinematicsData& kin);
  // Use this pose (arms stretched sideways) for the operator's limb lengths from now on.
  // Throws std::invalid_argument when the arm points are below confidence.
  void calibrateTPose(const BodyPose& pose);
  void reset();  // forget targets, filters and lengths (and the calibration)
  bool calibrated() const { return calibrated_; }

  const RetargetOutput& output() const { return out_; }
  const OutlierGate& gate() const { return gate_; }
  // A target's One Euro filter (its state, for diagnostics and tests).
  const OneEuroFilter& filter(Arm arm, bool wrist) const;
  // The operator's limb lengths in use [m]: upper arm and forearm per arm (0 until observed).
  double operatorLength(Arm arm, bool forearm) const;
  double robotLength(Arm arm, bool forearm) const;
  const RetargetConfig& config() const { return config_; }

 private:
  struct ArmState {
    int shoulder = -1, elbow = -1, wrist = -1;
    double robot_upper = 0.0, robot_fore = 0.0;
    double human_upper = 0.0, human_fore = 0.0;  // 0 = not known yet
    // Ring buffers of observed lengths (median_window each) and a scratch copy for the median.
    std::vector<double> upper_seen, fore_seen, scratch;
    int upper_count = 0, fore_count = 0, upper_next = 0, fore_next = 0;
    OneEuroFilter elbow_filter, wrist_filter;
    double elbow_time = 0.0, wrist_time = 0.0;  // capture time of the last update of each target
    Eigen::Vector3d bend = Eigen::Vector3d::Zero();  // bending direction in H (across the upper arm); 0: none yet
  };
  double observe(ArmState& arm, bool forearm, double length);
  // The forearm with a defined bending plane; dir: the unit bending direction used (in H), 0 if none.
  Eigen::Vector3d bendPlane(ArmState& arm, const Eigen::Vector3d& u, const Eigen::Vector3d& f, Eigen::Vector3d& dir) const;
  void updateArm(ArmState& arm, ArmTargets& out, const BodyPose& pose, BodyJoint s, BodyJoint e, BodyJoint w,
                 const Eigen::Matrix3d& R_SH, const Eigen::Matrix3d& R_WR, const kinematics::KinematicsData& kin);

  RetargetConfig config_;
  int torso_ = -1, head_ = -1;
  bool calibrated_ = false;
  std::array<ArmState, 2> arms_;
  OutlierGate gate_;
  BodyPose gated_;
  RetargetOutput out_;
};

// Human torso frame rotation (columns x, y, z) from the shoulders and hips; empty when degenerate.
std::optional<Eigen::Matrix3d> torsoFrame(const Eigen::Vector3d& left_shoulder, const Eigen::Vector3d& right_shoulder,
                                          const Eigen::Vector3d& left_hip, const Eigen::Vector3d& right_hip);

}  // namespace capstack::retargeting
