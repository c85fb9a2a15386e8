#include "capstack/retargeting/retargeter.hpp"

#include <algorithm>
#include <stdexcept>

namespace capstack::retargeting {
namespace {

int link(const model::RobotModel& m, const std::string& name) {
  const int i = m.linkIndex(name);
  if (i < 0) throw std::invalid_argument("retargeting: unknown link '" + name + "'");
  return i;
}

// Velocity of a target from its previous value; zero across gaps and for held points.
Eigen::Vector3d velocity(const std::optional<Eigen::Vector3d>& before, const Eigen::Vector3d& after, double t_before, double t,
                         double max_velocity) {
  const double dt = t - t_before;
  if (!before || !(dt > 1e-6) || dt > 0.25) return Eigen::Vector3d::Zero();
  Eigen::Vector3d v = (after - *before) / dt;
  const double n = v.norm();
  if (n > max_velocity) v *= max_velocity / n;
  return v;
}

Eigen::Vector3d limitJump(const std::optional<Eigen::Vector3d>& last, const Eigen::Vector3d& next, double max_jump) {
  if (!last) return next;
  const Eigen::Vector3d d = next - *last;
  const double n = d.norm();
  return n > max_jump ? Eigen::Vector3d(*last + d * (max_jump / n)) : next;
}

}  // namespace

const char* toString(Scaling s) {
  switch (s) {
    case Scaling::Limb: return "limb";
    case Scaling::Arm: return "arm";
    case Scaling::None: return "none";
  }
  return "limb";
}

std::optional<Scaling> scalingFromName(std::string_view name) {
  for (const Scaling s : {Scaling::Limb, Scaling::Arm, Scaling::None})
    if (name == toString(s)) return s;
  return std::nullopt;
}

std::optional<Eigen::Matrix3d> torsoFrame(const Eigen::Vector3d& ls, const Eigen::Vector3d& rs, const Eigen::Vector3d& lh,
                                          const Eigen::Vector3d& rh) {
  const Eigen::Vector3d z = 0.5 * (ls + rs) - 0.5 * (lh + rh);
  const Eigen::Vector3d across = ls - rs;
  if (z.norm() < 1e-3 || across.norm() < 1e-3) return std::nullopt;
  const Eigen::Vector3d zu = z.normalized();
  const Eigen::Vector3d y = across - across.dot(zu) * zu;
  if (y.norm() < 1e-3) return std::nullopt;
  Eigen::Matrix3d R;
  R.col(2) = zu;
  R.col(1) = y.normalized();
  R.col(0) = R.col(1).cross(R.col(2));
  return R;
}

Retargeter::Retargeter(const model::RobotModel& model, RetargetConfig config) : config_(std::move(config)) {
  if (config_.median_window < 1 || config_.median_window > 1000)
    throw std::invalid_argument("retargeting: median_window must be in [1, 1000]");
  torso_ = link(model, config_.torso_link);
  head_ = link(model, config_.head_link);
  kinematics::KinematicsData kin(model);
  kinematics::forwardKinematics(model, kin, model.neutralConfiguration());
  const RobotArmLinks* links[2] = {&config_.left, &config_.right};
  for (int a = 0; a < 2; ++a) {
    ArmState& arm = arms_[static_cast<std::size_t>(a)];
    arm.shoulder = link(model, links[a]->shoulder);
    arm.elbow = link(model, links[a]->elbow);
    arm.wrist = link(model, links[a]->wrist);
    auto at = [&](int l) { return kin.X_WL[static_cast<std::size_t>(l)].translation(); };
    arm.robot_upper = (at(arm.elbow) - at(arm.shoulder)).norm();
    arm.robot_fore = (at(arm.wrist) - at(arm.elbow)).norm();
    arm.elbow_filter.setParams(config_.filter);
    arm.wrist_filter.setParams(config_.filter);
    const auto w = static_cast<std::size_t>(config_.median_window);
    arm.upper_seen.assign(w, 0.0);
    arm.fore_seen.assign(w, 0.0);
    arm.scratch.assign(w, 0.0);
  }
}

double Retargeter::observe(ArmState& arm, bool forearm, double length) {
  std::vector<double>& seen = forearm ? arm.fore_seen : arm.upper_seen;
  int& count = forearm ? arm.fore_count : arm.upper_count;
  int& next = forearm ? arm.fore_next : arm.upper_next;
  seen[static_cast<std::size_t>(next)] = length;
  next = (next + 1) % config_.median_window;
  count = std::min(count + 1, config_.median_window);
  const auto n = static_cast<std::ptrdiff_t>(count);
  std::copy(seen.begin(), seen.begin() + n, arm.scratch.begin());
  std::nth_element(arm.scratch.begin(), arm.scratch.begin() + n / 2, arm.scratch.begin() + n);
  return arm.scratch[static_cast<std::size_t>(n / 2)];
}

void Retargeter::reset() {
  for (ArmState& arm : arms_) {
    arm.human_upper = arm.human_fore = 0.0;
    arm.upper_count = arm.fore_count = arm.upper_next = arm.fore_next = 0;
    arm.elbow_filter.reset();
    arm.wrist_filter.reset();
  }
  calibrated_ = false;
  out_ = {};
}

double Retargeter::operatorLength(Arm arm, bool forearm) const {
  const ArmState& a = arms_[static_cast<std::size_t>(arm)];
  return forearm ? a.human_fore : a.human_upper;
}

double Retargeter::robotLength(Arm arm, bool forearm) const {
  const ArmState& a = arms_[static_cast<std::size_t>(arm)];
  return forearm ? a.robot_fore : a.robot_upper;
}

void Retargeter::calibrateTPose(const BodyPose& pose) {
  const BodyJoint joints[2][3] = {{BodyJoint::LeftShoulder, BodyJoint::LeftElbow, BodyJoint::LeftWrist},
                                  {BodyJoint::RightShoulder, BodyJoint::RightElbow, BodyJoint::RightWrist}};
  double lengths[2][2];
  for (int a = 0; a < 2; ++a) {
    for (const BodyJoint j : joints[a])
      if (pose[j].confidence < config_.min_confidence)
        throw std::invalid_argument(std::string("T-pose calibration: ") + toString(j) + " below the confidence threshold");
    lengths[a][0] = (pose[joints[a][1]].p - pose[joints[a][0]].p).norm();
    lengths[a][1] = (pose[joints[a][2]].p - pose[joints[a][1]].p).norm();
    if (lengths[a][0] < 0.05 || lengths[a][1] < 0.05) throw std::invalid_argument("T-pose calibration: limb shorter than 5 cm");
  }
  for (int a = 0; a < 2; ++a) {
    arms_[static_cast<std::size_t>(a)].human_upper = lengths[a][0];
    arms_[static_cast<std::size_t>(a)].human_fore = lengths[a][1];
  }
  calibrated_ = true;
}

void Retargeter::updateArm(ArmState& arm, ArmTargets& out, const BodyPose& pose, BodyJoint s, BodyJoint e, BodyJoint w,
                           const Eigen::Matrix3d& R_SH, const Eigen::Matrix3d& R_WR, const kinematics::KinematicsData& kin) {
  out.elbow_velocity.setZero();
  out.wrist_velocity.setZero();
  const Keypoint &S = pose[s], &E = pose[e], &W = pose[w];
  if (S.confidence < config_.min_confidence || E.confidence < config_.min_confidence) return;  // hold both
  const bool wrist_ok = W.confidence >= config_.min_confidence;
  const double upper = (E.p - S.p).norm(), fore = wrist_ok ? (W.p - E.p).norm() : 0.0;
  if (!calibrated_) {
    if (upper >= 0.05) arm.human_upper = observe(arm, false, upper);
    if (wrist_ok && fore >= 0.05) arm.human_fore = observe(arm, true, fore);
  }
  if (arm.human_upper <= 0.0) return;
  double s_upper = 1.0, s_fore = 1.0;
  if (config_.scaling == Scaling::Limb) {
    s_upper = arm.robot_upper / arm.human_upper;
    s_fore = arm.human_fore > 0.0 ? arm.robot_fore / arm.human_fore : 0.0;
  } else if (config_.scaling == Scaling::Arm) {
    s_upper = s_fore = arm.human_fore > 0.0 ? (arm.robot_upper + arm.robot_fore) / (arm.human_upper + arm.human_fore) : 0.0;
  }
  if (!(s_upper > 0.0)) return;  // "arm" scaling waits for a forearm length
  const Eigen::Vector3d S_R = kin.X_WL[static_cast<std::size_t>(arm.shoulder)].translation();
  const Eigen::Vector3d elbow = S_R + R_WR * s_upper * (R_SH.transpose() * (E.p - S.p));
  const double t = pose.capture_time;
  const Eigen::Vector3d elbow_f = limitJump(out.elbow, arm.elbow_filter.filter(elbow, t), config_.max_jump);
  out.elbow_velocity = velocity(out.elbow, elbow_f, arm.elbow_time, t, config_.max_velocity);
  out.elbow = elbow_f;
  arm.elbow_time = t;
  if (!wrist_ok || !(s_fore > 0.0)) return;
  Eigen::Vector3d wrist = elbow + R_WR * s_fore * (R_SH.transpose() * (W.p - E.p));
  const double reach = config_.reach_fraction * (arm.robot_upper + arm.robot_fore);
  out.wrist_clamped = (wrist - S_R).norm() > reach;
  if (out.wrist_clamped) wrist = S_R + (wrist - S_R).normalized() * reach;
  const Eigen::Vector3d wrist_f = limitJump(out.wrist, arm.wrist_filter.filter(wrist, t), config_.max_jump);
  out.wrist_velocity = velocity(out.wrist, wrist_f, arm.wrist_time, t, config_.max_velocity);
  out.wrist = wrist_f;
  arm.wrist_time = t;
}

const RetargetOutput& Retargeter::update(const BodyPose& pose, const kinematics::KinematicsData& kin) {
  const double c = config_.min_confidence;
  out_.torso_valid = false;
  for (ArmTargets& a : out_.arms) a.elbow_velocity.setZero(), a.wrist_velocity.setZero();
  for (const BodyJoint j : {BodyJoint::LeftShoulder, BodyJoint::RightShoulder, BodyJoint::LeftHip, BodyJoint::RightHip})
    if (pose[j].confidence < c) return out_;
  const auto R_SH = torsoFrame(pose[BodyJoint::LeftShoulder].p, pose[BodyJoint::RightShoulder].p, pose[BodyJoint::LeftHip].p,
                               pose[BodyJoint::RightHip].p);
  if (!R_SH) return out_;
  out_.torso_valid = true;
  const Eigen::Matrix3d R_WR = kin.X_WL[static_cast<std::size_t>(torso_)].linear();
  out_.X_WH.linear() = R_WR * R_SH->transpose();
  const Eigen::Vector3d O_H = 0.5 * (pose[BodyJoint::LeftShoulder].p + pose[BodyJoint::RightShoulder].p);
  const Eigen::Vector3d O_R = 0.5 * (kin.X_WL[static_cast<std::size_t>(arms_[0].shoulder)].translation() +
                                     kin.X_WL[static_cast<std::size_t>(arms_[1].shoulder)].translation());
  out_.X_WH.translation() = O_R - out_.X_WH.linear() * O_H;
  updateArm(arms_[0], out_.arms[0], pose, BodyJoint::LeftShoulder, BodyJoint::LeftElbow, BodyJoint::LeftWrist, *R_SH, R_WR, kin);
  updateArm(arms_[1], out_.arms[1], pose, BodyJoint::RightShoulder, BodyJoint::RightElbow, BodyJoint::RightWrist, *R_SH, R_WR, kin);
  const Keypoint &nose = pose[BodyJoint::Nose], &le = pose[BodyJoint::LeftEar], &re = pose[BodyJoint::RightEar];
  if (nose.confidence >= c && le.confidence >= c && re.confidence >= c) {
    const Eigen::Vector3d d = nose.p - 0.5 * (le.p + re.p);
    if (d.norm() > 1e-3) {
      const Eigen::Vector3d dir = R_WR * (R_SH->transpose() * d.normalized());
      out_.gaze = kin.X_WL[static_cast<std::size_t>(head_)].translation() + dir;
    }
  }
  return out_;
}

}  // namespace capstack::retargeting
