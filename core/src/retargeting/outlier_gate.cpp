#include "capstack/retargeting/outlier_gate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace capstack::retargeting {
namespace {

constexpr double kMinDt = 1.0 / 240.0;  // floor of the speed check's interval (duplicate stamps)
constexpr double kMinBone = 0.02;       // [m] shorter "bones" (degenerate frames) are not learnt

std::size_t idx(BodyJoint j) { return static_cast<std::size_t>(j); }

}  // namespace

const char* toString(KeypointState s) {
  switch (s) {
    case KeypointState::Missing: return "missing";
    case KeypointState::Ok: return "ok";
    case KeypointState::Held: return "held";
    case KeypointState::Dropped: return "dropped";
  }
  return "missing";
}

const char* toString(Rejection r) {
  switch (r) {
    case Rejection::None: return "none";
    case Rejection::Confidence: return "confidence";
    case Rejection::Speed: return "speed";
    case Rejection::Bone: return "bone";
  }
  return "none";
}

OutlierGate::OutlierGate(GateParams params, double min_confidence) : params_(params), min_confidence_(min_confidence) {
  if (params_.bone_window < 1 || params_.bone_window > 1000)
    throw std::invalid_argument("retargeting: outliers.bone_window must be in [1, 1000]");
  for (Bone& b : bones_) {
    b.seen.assign(static_cast<std::size_t>(params_.bone_window), 0.0);
    b.scratch.assign(static_cast<std::size_t>(params_.bone_window), 0.0);
  }
}

void OutlierGate::reset() {
  slots_ = {};
  for (Bone& b : bones_) b.count = b.next = 0, b.median = 0.0;
}

double OutlierGate::boneLength(int bone) const { return bones_[static_cast<std::size_t>(bone)].median; }

void OutlierGate::observe(Bone& b, double length) {
  b.seen[static_cast<std::size_t>(b.next)] = length;
  b.next = (b.next + 1) % params_.bone_window;
  b.count = std::min(b.count + 1, params_.bone_window);
  const auto n = static_cast<std::ptrdiff_t>(b.count);
  std::copy(b.seen.begin(), b.seen.begin() + n, b.scratch.begin());
  std::nth_element(b.scratch.begin(), b.scratch.begin() + n / 2, b.scratch.begin() + n);
  b.median = b.scratch[static_cast<std::size_t>(n / 2)];
}

void OutlierGate::apply(BodyPose& pose) {
  const double t = pose.capture_time;
  std::array<Rejection, kBodyJointCount> why{};
  // Distance moved since the last accepted sample (infinite without one), for the torso rule.
  std::array<double, kBodyJointCount> moved{};
  for (int j = 0; j < kBodyJointCount; ++j) {
    const Slot& s = slots_[static_cast<std::size_t>(j)];
    const Keypoint& k = pose.joints[static_cast<std::size_t>(j)];
    moved[static_cast<std::size_t>(j)] = s.has_good ? (k.p - s.good).norm() : std::numeric_limits<double>::infinity();
    if (k.confidence < min_confidence_ || !(k.confidence > 0.0)) why[static_cast<std::size_t>(j)] = Rejection::Confidence;
    else if (s.has_good && moved[static_cast<std::size_t>(j)] > params_.max_speed * std::max(t - s.good_time, kMinDt))
      why[static_cast<std::size_t>(j)] = Rejection::Speed;
  }
  auto ok = [&](BodyJoint j) { return why[idx(j)] == Rejection::None; };
  auto broken = [&](int b, double length) {
    const Bone& bone = bones_[static_cast<std::size_t>(b)];
    return bone.count >= kBoneWarmup && std::abs(length - bone.median) > params_.bone_tolerance * bone.median;
  };
  for (int b = 0; b < kTorsoBones; ++b) {
    const auto [a, c] = kBones[static_cast<std::size_t>(b)];
    if (!ok(a) || !ok(c) || !broken(b, (pose[a].p - pose[c].p).norm())) continue;
    why[idx(moved[idx(a)] > moved[idx(c)] ? a : c)] = Rejection::Bone;
  }
  for (int b = kTorsoBones; b < kBoneCount; ++b) {
    const auto [inner, outer] = kBones[static_cast<std::size_t>(b)];
    if (!ok(outer)) continue;
    const Slot& in = slots_[idx(inner)];
    const bool held = !ok(inner) && in.has_good && t - in.good_time <= params_.hold_time;
    if (!ok(inner) && !held) continue;
    const Eigen::Vector3d& p_inner = ok(inner) ? pose[inner].p : in.good;
    if (broken(b, (pose[outer].p - p_inner).norm())) why[idx(outer)] = Rejection::Bone;
  }
  for (int b = 0; b < kBoneCount; ++b) {
    const auto [a, c] = kBones[static_cast<std::size_t>(b)];
    const double length = (pose[a].p - pose[c].p).norm();
    if (ok(a) && ok(c) && length >= kMinBone) observe(bones_[static_cast<std::size_t>(b)], length);
  }
  for (int j = 0; j < kBodyJointCount; ++j) {
    Slot& s = slots_[static_cast<std::size_t>(j)];
    Keypoint& k = pose.joints[static_cast<std::size_t>(j)];
    s.rejection = why[static_cast<std::size_t>(j)];
    if (s.rejection == Rejection::None) {
      s.state = KeypointState::Ok;
      s.has_good = true;
      s.good = k.p;
      s.good_confidence = k.confidence;
      s.good_time = t;
      continue;
    }
    // A point that was never seen (a format without ears) is missing, not rejected.
    if (s.rejection != Rejection::Confidence || s.has_good) ++s.rejections;
    if (s.has_good && t - s.good_time <= params_.hold_time) {
      s.state = KeypointState::Held;
      k.p = s.good;
      k.confidence = s.good_confidence;
    } else {
      if (s.has_good || s.state == KeypointState::Held) s.state = KeypointState::Dropped;
      else if (s.state != KeypointState::Dropped) s.state = KeypointState::Missing;
      s.has_good = false;
      k.confidence = 0.0;
    }
  }
}

}  // namespace capstack::retargeting
