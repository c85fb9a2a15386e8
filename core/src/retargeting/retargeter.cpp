#include "capstack/retargeting/retargeter.hpp"

#include <algorithm>
#include <cmath>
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

// Pull p into the ball of `radius` around `centre`; true when it was outside.
bool clampInto(Eigen::Vector3d& p, const Eigen::Vector3d& centre, double radius) {
  const Eigen::Vector3d d = p - centre;
  const double n = d.norm();
  if (!(n > radius * (1.0 + 1e-9))) return false;
  p = centre + d * (radius / n);
  return true;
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

Retargeter::Retargeter(const model::RobotModel& model, RetargetConfig config)
    : config_(std::move(config)), gate_(config_.outliers, config_.min_confidence) {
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
    arm.bend.setZero();
  }
  gate_.reset();
  calibrated_ = false;
  out_ = {};
}

double Retargeter::operatorLength(Arm arm, bool forearm) const {
  const ArmState& a = arms_[static_cast<std::size_t>(arm)];
  return forearm ? a.human_fore : a.human_upper;
}

const OneEuroFilter& Retargeter::filter(Arm arm, bool wrist) const {
  const ArmState& a = arms_[static_cast<std::size_t>(arm)];
  return wrist ? a.wrist_filter : a.elbow_filter;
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

// The forearm f (operator's torso frame) with a defined bending plane when the arm is straight
// (see the header); u is the upper arm.
Eigen::Vector3d Retargeter::bendPlane(ArmState& arm, const Eigen::Vector3d& u, const Eigen::Vector3d& f, Eigen::Vector3d& dir) const {
  dir.setZero();
  const double nu = u.norm();
  if (nu < 1e-6 || f.norm() < 1e-6) return f;
  const Eigen::Vector3d uh = u / nu;
  const Eigen::Vector3d along = f.dot(uh) * uh, across = f - along;
  const double bend = std::atan2(across.norm(), f.dot(uh));
  const double lo = config_.straight_below, hi = config_.straight_above;
  double w = hi > lo ? std::clamp((bend - lo) / (hi - lo), 0.0, 1.0) : (bend >= lo ? 1.0 : 0.0);
  if (w >= 1.0) {
    if (across.norm() > 1e-9) arm.bend = dir = across.normalized();
    return f;
  }
  w = w * w * (3.0 - 2.0 * w);
  Eigen::Vector3d d = arm.bend - arm.bend.dot(uh) * uh;
  if (d.norm() < 1e-3) {  // no plane seen yet (or the upper arm turned onto it): bend forwards, or up
    const Eigen::Vector3d ref = std::abs(uh.x()) > 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
    d = ref - ref.dot(uh) * uh;
  }
  d.normalize();
  const Eigen::Vector3d out = along + w * across + (1.0 - w) * std::max(0.0, across.dot(d)) * d;
  const Eigen::Vector3d out_across = out - out.dot(uh) * uh;
  dir = out_across.norm() > 1e-3 * f.norm() ? Eigen::Vector3d(out_across.normalized()) : d;
  return out;
}

void Retargeter::updateArm(ArmState& arm, ArmTargets& out, const BodyPose& pose, BodyJoint s, BodyJoint e, BodyJoint w,
                           const Eigen::Matrix3d& R_SH, const Eigen::Matrix3d& R_WR, const kinematics::KinematicsData& kin) {
  out.elbow_velocity.setZero();
  out.wrist_velocity.setZero();
  out.elbow_set = out.wrist_set = false;
  const Keypoint &S = pose[s], &E = pose[e], &W = pose[w];
  const double c = config_.min_confidence;
  auto dropWrist = [&] {
    out.wrist.reset();
    out.wrist_clamped = false;
    arm.wrist_filter.reset();
  };
  if (S.confidence < c || E.confidence < c) {  // dropped (or never seen): no targets
    out.elbow.reset();
    out.elbow_clamped = false;
    arm.elbow_filter.reset();
    dropWrist();
    return;
  }
  if (W.confidence < c) dropWrist();
  if (!gate_.fresh(s) || !gate_.fresh(e)) return;  // a held point: both targets hold
  const bool wrist_ok = W.confidence >= c && gate_.fresh(w);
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
  const double t = pose.capture_time;
  const Eigen::Vector3d u_H = R_SH.transpose() * (E.p - S.p);
  const Eigen::Vector3d elbow_raw = S_R + R_WR * s_upper * u_H;
  Eigen::Vector3d elbow = elbow_raw, wrist = Eigen::Vector3d::Zero();
  out.elbow_clamped = clampInto(elbow, S_R, arm.robot_upper);
  const bool has_wrist = wrist_ok && s_fore > 0.0;
  if (has_wrist) {
    Eigen::Vector3d bend_H;
    const Eigen::Vector3d f_H = bendPlane(arm, u_H, R_SH.transpose() * (W.p - E.p), bend_H);
    wrist = elbow_raw + R_WR * s_fore * f_H;
    const double reach = config_.reach_fraction * (arm.robot_upper + arm.robot_fore);
    out.wrist_clamped = clampInto(wrist, S_R, reach);
    // A wrist pulled in towards the shoulder no longer fits the elbow target with the robot's
    // limb lengths: the robot must bend its elbow, in a direction the targets would leave open
    // (the upper-arm roll would be free). Put the elbow where the robot's arm, bent in the
    // operator's (or the held) bending plane, reaches the wrist target.
    if (out.wrist_clamped && bend_H.squaredNorm() > 0.0) {
      const double r = (wrist - S_R).norm(), lu = arm.robot_upper, lf = arm.robot_fore;
      const Eigen::Vector3d wh = (wrist - S_R) / r;
      Eigen::Vector3d side = R_WR * bend_H;
      side -= side.dot(wh) * wh;
      if (r > 1e-6 && side.norm() > 1e-6) {
        const double cos_a = std::clamp((lu * lu + r * r - lf * lf) / (2.0 * lu * r), -1.0, 1.0);
        elbow = S_R + lu * (cos_a * wh - std::sqrt(1.0 - cos_a * cos_a) * side.normalized());
      }
    }
  }
  Eigen::Vector3d elbow_f = limitJump(out.elbow, arm.elbow_filter.filter(elbow, t), config_.max_jump);
  out.elbow_clamped = clampInto(elbow_f, S_R, arm.robot_upper) || out.elbow_clamped;
  out.elbow_velocity = velocity(out.elbow, elbow_f, arm.elbow_time, t, config_.max_velocity);
  out.elbow = elbow_f;
  out.elbow_set = true;
  arm.elbow_time = t;
  if (!has_wrist) return;
  const double reach = config_.reach_fraction * (arm.robot_upper + arm.robot_fore);
  Eigen::Vector3d wrist_f = limitJump(out.wrist, arm.wrist_filter.filter(wrist, t), config_.max_jump);
  out.wrist_clamped = clampInto(wrist_f, S_R, reach) || out.wrist_clamped;
  out.wrist_velocity = velocity(out.wrist, wrist_f, arm.wrist_time, t, config_.max_velocity);
  out.wrist = wrist_f;
  out.wrist_set = true;
  arm.wrist_time = t;
}

const RetargetOutput& Retargeter::update(const BodyPose& pose, const kinematics::KinematicsData& kin) {
  const double c = config_.min_confidence;
  gated_ = pose;
  gate_.apply(gated_);
  const BodyPose& p = gated_;
  out_.torso_valid = false;
  for (ArmTargets& a : out_.arms) {
    a.elbow_velocity.setZero(), a.wrist_velocity.setZero();
    a.elbow_set = a.wrist_set = false;
  }
  for (const BodyJoint j : {BodyJoint::LeftShoulder, BodyJoint::RightShoulder, BodyJoint::LeftHip, BodyJoint::RightHip})
    if (p[j].confidence < c) {  // a torso point dropped (or never seen): every arm target goes
      for (int a = 0; a < 2; ++a) {
        ArmTargets& o = out_.arms[static_cast<std::size_t>(a)];
        o.elbow.reset(), o.wrist.reset();
        o.elbow_clamped = o.wrist_clamped = false;
        arms_[static_cast<std::size_t>(a)].elbow_filter.reset();
        arms_[static_cast<std::size_t>(a)].wrist_filter.reset();
      }
      return out_;
    }
  // The torso frame is an input of every target: with a torso point held, every target holds.
  for (const BodyJoint j : {BodyJoint::LeftShoulder, BodyJoint::RightShoulder, BodyJoint::LeftHip, BodyJoint::RightHip})
    if (!gate_.fresh(j)) return out_;
  const auto R_SH = torsoFrame(p[BodyJoint::LeftShoulder].p, p[BodyJoint::RightShoulder].p, p[BodyJoint::LeftHip].p,
                               p[BodyJoint::RightHip].p);
  if (!R_SH) return out_;
  out_.torso_valid = true;
  const Eigen::Matrix3d R_WR = kin.X_WL[static_cast<std::size_t>(torso_)].linear();
  out_.X_WH.linear() = R_WR * R_SH->transpose();
  const Eigen::Vector3d O_H = 0.5 * (p[BodyJoint::LeftShoulder].p + p[BodyJoint::RightShoulder].p);
  const Eigen::Vector3d O_R = 0.5 * (kin.X_WL[static_cast<std::size_t>(arms_[0].shoulder)].translation() +
                                     kin.X_WL[static_cast<std::size_t>(arms_[1].shoulder)].translation());
  out_.X_WH.translation() = O_R - out_.X_WH.linear() * O_H;
  updateArm(arms_[0], out_.arms[0], p, BodyJoint::LeftShoulder, BodyJoint::LeftElbow, BodyJoint::LeftWrist, *R_SH, R_WR, kin);
  updateArm(arms_[1], out_.arms[1], p, BodyJoint::RightShoulder, BodyJoint::RightElbow, BodyJoint::RightWrist, *R_SH, R_WR, kin);
  const Keypoint &nose = p[BodyJoint::Nose], &le = p[BodyJoint::LeftEar], &re = p[BodyJoint::RightEar];
  if (gate_.fresh(BodyJoint::Nose) && gate_.fresh(BodyJoint::LeftEar) && gate_.fresh(BodyJoint::RightEar) && nose.confidence >= c &&
      le.confidence >= c && re.confidence >= c) {
    const Eigen::Vector3d d = nose.p - 0.5 * (le.p + re.p);
    if (d.norm() > 1e-3) {
      const Eigen::Vector3d dir = R_WR * (R_SH->transpose() * d.normalized());
      out_.gaze = kin.X_WL[static_cast<std::size_t>(head_)].translation() + dir;
    }
  }
  return out_;
}

}  // namespace capstack::retargeting
