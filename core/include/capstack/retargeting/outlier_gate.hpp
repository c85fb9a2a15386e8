#pragma once
// Per-keypoint outlier gating of body-tracker frames, before anything is filtered. A sample is
// rejected when
//   - its confidence is below min_confidence,
//   - it moved faster than max_speed since the point's last accepted sample
//     (|p − p_good| > max_speed · max(t − t_good, 1/240 s)), or
//   - a bone it ends breaks the skeleton's own lengths: | |a − b| − L | > bone_tolerance · L, with L
//     the running median of that bone's accepted lengths (checked once it has 5 samples). Torso
//     bones (shoulders, shoulder–hip, hips) reject the end that moved more; arm bones are checked
//     from the shoulder outwards and reject the outer end (elbow against the shoulder, wrist
//     against the elbow, whose accepted or held value is used).
// A rejected point holds its last accepted value for at most hold_time, then it is dropped
// (confidence 0) and the next sample that passes confidence and bones is accepted afresh.
// apply() allocates nothing (fixed median windows).

#include "capstack/retargeting/body_pose.hpp"

#include <array>
#include <cstdint>
#include <vector>

namespace capstack::retargeting {

struct GateParams {
  double max_speed = 6.0;        // [m/s] fastest plausible keypoint motion
  double bone_tolerance = 0.3;   // allowed deviation from a bone's running length, fraction of it
  double hold_time = 0.5;        // [s] a rejected point holds its last good value this long
  int bone_window = 31;          // accepted samples in each bone's running median (1..1000)
};

enum class KeypointState : std::uint8_t { Missing, Ok, Held, Dropped };
enum class Rejection : std::uint8_t { None, Confidence, Speed, Bone };
const char* toString(KeypointState s);  // "missing", "ok", "held", "dropped"
const char* toString(Rejection r);      // "none", "confidence", "speed", "bone"

class OutlierGate {
 public:
  // Throws std::invalid_argument for a bone_window outside [1, 1000].
  OutlierGate(GateParams params, double min_confidence);

  // Gate one frame in place: accepted points are kept, held points get their last good value and
  // confidence, dropped and missing points confidence 0.
  void apply(BodyPose& pose);
  void reset();

  bool fresh(BodyJoint j) const { return slot(j).state == KeypointState::Ok; }  // accepted this frame
  KeypointState state(BodyJoint j) const { return slot(j).state; }
  Rejection rejection(BodyJoint j) const { return slot(j).rejection; }  // this frame's reason
  std::uint64_t rejections(BodyJoint j) const { return slot(j).rejections; }  // since reset
  // The running median of a bone's accepted lengths (0 until it has samples); bones as kBones.
  double boneLength(int bone) const;
  static constexpr int kBoneCount = 8;
  static constexpr std::array<std::array<BodyJoint, 2>, kBoneCount> kBones = {{
      {BodyJoint::LeftShoulder, BodyJoint::RightShoulder}, {BodyJoint::LeftShoulder, BodyJoint::LeftHip},
      {BodyJoint::RightShoulder, BodyJoint::RightHip},     {BodyJoint::LeftHip, BodyJoint::RightHip},
      {BodyJoint::LeftShoulder, BodyJoint::LeftElbow},     {BodyJoint::LeftElbow, BodyJoint::LeftWrist},
      {BodyJoint::RightShoulder, BodyJoint::RightElbow},   {BodyJoint::RightElbow, BodyJoint::RightWrist}}};
  static constexpr int kTorsoBones = 4;  // the first four
  static constexpr int kBoneWarmup = 5;  // samples before a bone is checked

  const GateParams& params() const { return params_; }

 private:
  struct Slot {
    KeypointState state = KeypointState::Missing;
    Rejection rejection = Rejection::None;
    bool has_good = false;
    Eigen::Vector3d good = Eigen::Vector3d::Zero();
    double good_confidence = 0.0, good_time = 0.0;
    std::uint64_t rejections = 0;
  };
  struct Bone {
    std::vector<double> seen, scratch;  // ring buffer of accepted lengths, scratch for the median
    int count = 0, next = 0;
    double median = 0.0;
  };
  const Slot& slot(BodyJoint j) const { return slots_[static_cast<std::size_t>(j)]; }
  void observe(Bone& b, double length);

  GateParams params_;
  double min_confidence_;
  std::array<Slot, kBodyJointCount> slots_{};
  std::array<Bone, kBoneCount> bones_;
};

}  // namespace capstack::retargeting
