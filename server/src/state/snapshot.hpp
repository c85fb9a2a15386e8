#pragma once
// What the control loop publishes after every tick: plain data copied out of the controller, so
// the publisher can serialise it without touching the controller. Buffers are sized when the
// stack changes; copying a tick into them does not allocate.

#include "capstack/controller/controller.hpp"
#include "capstack/retargeting/body_pose.hpp"
#include "capstack/retargeting/outlier_gate.hpp"

#include <Eigen/Geometry>

#include <array>
#include <atomic>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace capstack::server {

struct PairSnap {
  int pair = 0;
  double distance = 0.0;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), b = Eigen::Vector3d::Zero();
  bool active = false;
};

struct ObjectSnap {
  std::string name;  // capacity reserved: assigning a short name does not allocate
  int shape = 0;     // geometry::Shape index: 0 sphere, 1 box, 2 capsule
  Eigen::Vector3d dims = Eigen::Vector3d::Zero();  // sphere r; box size; capsule r, length
  Eigen::Vector3d position = Eigen::Vector3d::Zero(), velocity = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  int slot = 0;      // collision-model object slot (as set_object's ack)
  bool stale = false;
};

// Marker perception (docs/markers.md): the tags of each camera's last processed frame and every
// marker-tracked object. Strings and vectors are reserved when the loop is set up.
struct TagSnap {
  int id = -1;
  std::string object;  // "" when the tag is not in the object map
  double margin = 0.0, error = 0.0;
  bool has_pose = false;
  std::array<double, 8> corners{};  // x0 y0 … x3 y3, AprilTag pixel convention
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // the tag in the world
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

struct CameraSnap {
  std::string name;
  std::uint64_t frames = 0;  // frames processed
  double stamp = 0.0;        // capture time of the last one [Unix s]
  int width = 0, height = 0;
  double detect_seconds = 0.0;
  std::string error;  // of the last frame, "" when it was fine
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // camera pose in the world at the last frame
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  std::vector<TagSnap> tags;  // sized to the capacity; the first tag_count are live
  std::size_t tag_count = 0;
};

struct TrackedSnap {
  std::string name, camera;
  int tag = -1;
  const char* role = "obstacle";
  Eigen::Vector3d position = Eigen::Vector3d::Zero(), velocity = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  bool stale = false, seen = false;
  double last_seen = 0.0;  // control time of the last observation [s]
  std::uint64_t observations = 0;
  std::string missing_task;  // a target task named by the object map that is not on the stack
  const char* suspended_by = nullptr;  // "skeleton": a grasp target waits while the skeleton stream owns the arms
};

// Object or operator (docs/markers.md): the mode of each task an object of the map steers.
struct TargetModeSnap {
  std::string task;
  const char* mode = "object";  // perception::targetModeName
  double weight = 0.5;          // blend: the object's share
  int steered_by = -1;          // index in `tracked` of the object writing the task this tick; -1: none
};

struct TaskSnap {
  enum class Target : std::uint8_t { None, Position, Orientation, Pose, Gaze, MultiPoint };
  std::string name;
  int level = 0;
  double error = 0.0;
  Target target = Target::None;
  Eigen::Vector3d position = Eigen::Vector3d::Zero(), current = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  std::vector<std::string> point_names;        // multi-point
  std::vector<Eigen::Vector3d> point_targets;  // multi-point
  std::vector<std::uint8_t> point_has_target;  // multi-point
  std::vector<Eigen::Vector3d> point_current;  // multi-point: where the points are
};

// Why a retargeted point lags its target: the constraint of a level above the skeleton task that
// is active and acts on the point's arm (filled every tick while the stream drives the robot).
struct LagSnap {
  enum class Limit : std::uint8_t { None, JointLimit, Velocity, Collision };
  double distance = 0.0;  // robot point → its target [m]
  Limit limit = Limit::None;
  const char* joint = nullptr;  // JointLimit, Velocity: the joint's name (the model's, it outlives snapshots)
  bool upper = false;     // JointLimit: at the upper limit
  int pair = -1;          // Collision: collision pair index
};

// The skeleton stream as the loop last applied it (fixed size: copying it does not allocate).
struct SkeletonSnap {
  static constexpr int kTargets = 4;  // left_elbow, left_wrist, right_elbow, right_wrist
  std::uint64_t frames = 0;           // frames applied since start or skeleton_clear; 0: none
  double stamp = 0.0, received = 0.0, applied = 0.0;  // capture, arrival, applied [Unix s]
  const char* format = "";
  std::string source;  // capacity reserved
  bool torso_valid = false, calibrated = false;
  // The operator's keypoints in the robot's world (torso frames aligned, unscaled), confidence.
  std::array<Eigen::Vector3d, retargeting::kBodyJointCount> keypoints{};
  std::array<double, retargeting::kBodyJointCount> confidence{};
  std::array<Eigen::Vector3d, kTargets> targets{};
  std::array<bool, kTargets> has_target{}, clamped{};  // clamped: pulled into the robot's workspace
  std::array<retargeting::KeypointState, retargeting::kBodyJointCount> gate{};  // outlier gate per joint
  std::array<std::uint64_t, retargeting::kBodyJointCount> rejections{};      // rejected samples per joint
  std::optional<Eigen::Vector3d> gaze;
  std::array<double, 4> operator_lengths{};  // left upper, left fore, right upper, right fore [m]
  std::array<LagSnap, kTargets> lag{};        // per tick, see SkeletonDriver::lagReport
};

struct LevelSnap {
  int rows = 0, active = 0;
  double residual = 0.0;
  int first_task = 0, task_count = 0;  // into Snapshot::tasks
};

struct Snapshot {
  std::uint64_t tick = 0;
  double time = 0.0;   // control time [s]
  double stamp = 0.0;  // Unix time at the end of the tick [s]
  double jitter = 0.0; // wake-up lateness of the tick [s]
  std::uint64_t stack_version = 0;
  solver::Status status = solver::Status::Solved;
  int iterations = 0;
  bool held = false, estop = false, watchdog = false;
  std::uint64_t operator_session = 0;  // 0: nobody
  controller::TickTiming timing;
  Eigen::VectorXd q, qdot;
  // The robot backend: the command sent after the tick, and a measuring backend's state.
  Eigen::VectorXd q_commanded, qdot_measured;
  bool measured = false, has_qdot_measured = false;
  const char* robot_fault = nullptr;  // a static cause string, nullptr: none
  double tracking_error = 0.0;
  Eigen::VectorXd tracking;  // per joint q_measured − the previous tick's command
  std::vector<Eigen::Matrix<double, 7, 1>> capsules;
  std::vector<Eigen::Matrix<double, 7, 1>> links;  // [x y z qx qy qz qw] per model link, world frame
  std::vector<PairSnap> pairs;  // reserved to the pair count
  std::size_t culled = 0;
  std::vector<ObjectSnap> objects;  // sized to the object capacity; the first object_count are live
  std::size_t object_count = 0;
  std::vector<LevelSnap> levels;
  std::vector<TaskSnap> tasks;
  std::vector<CameraSnap> cameras;   // empty: the scenario has no perception
  std::vector<TrackedSnap> tracked;  // one per object of the object map
  std::vector<TargetModeSnap> target_modes;  // one per task a gaze or grasp object steers
  SkeletonSnap skeleton;
};

// Single-producer single-consumer triple buffer: the loop always has a buffer to write, the
// reader always gets the newest complete one, nobody waits.
class SnapshotBuffer {
 public:
  Snapshot& back() { return buffers_[back_]; }
  // Publish back(); the loop continues on another buffer.
  void publish() { back_ = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel) & kIndex; }
  // The newest published snapshot (reader side); false when nothing new since the last call.
  bool update() {
    if ((middle_.load(std::memory_order_relaxed) & kFresh) == 0) return false;
    front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
    return true;
  }
  const Snapshot& front() const { return buffers_[front_]; }
  // Before the loop starts: apply `f` to all three buffers (sizing).
  template <class F>
  void forEach(F&& f) {
    for (auto& b : buffers_) f(b);
  }

 private:
  static constexpr unsigned kFresh = 4, kIndex = 3;
  Snapshot buffers_[3];
  unsigned back_ = 0, front_ = 1;
  std::atomic<unsigned> middle_{2};
};

}  // namespace capstack::server
