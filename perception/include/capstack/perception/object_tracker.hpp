#pragma once
// Smoothing, velocity and staleness of marker-tracked objects: one alpha-beta filter per object
// on the position (which gives a lag-free velocity estimate for an object moving at constant
// speed), spherical interpolation on the orientation. An object not observed for `stale_after`
// seconds is stale: it keeps its last pose, its velocity is zeroed.

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <map>
#include <string>
#include <vector>

namespace capstack::perception {

struct TrackerConfig {
  double alpha = 0.5;         // position / orientation gain per observation, (0, 1]; 1 = no smoothing
  double beta = 0.17;         // velocity gain per observation, [0, 1) (0.17 ≈ the steady-state optimum for alpha 0.5)
  double max_speed = 3.0;     // [m/s] velocity estimates are clamped to this
  double stale_after = 0.5;   // [s] without an observation
  bool keep_stale = true;     // stale obstacles stay in the collision matrix at their last pose
  double reset_after = 1.0;   // [s] a gap this long restarts the filter at the new observation
  double predict = 0.2;       // [s] an obstacle moves on with its velocity this long after an observation
  double blend = 0.1;         // [s] time constant over which the controller's copy catches up a correction (0: jump)
};

TrackerConfig parseTrackerConfig(const nlohmann::json& j, const std::string& where);

struct TrackedObject {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  double last_seen = 0.0;     // tracker time of the last observation [s]
  double last_stamp = 0.0;    // capture stamp of the last observation [s]
  std::uint64_t observations = 0;
  bool stale = false;
  bool restarted = false;     // the filter (re)started at the last observation (new, or after reset_after)
};

// The motion an object is handed to the controller with (collision matrix pose and velocity,
// task targets). It follows the tracker's estimate — the filtered pose predicted with the
// velocity for up to `predict` after the last observation — continuously: each step moves it by
// exactly the velocity it was given at the previous step, and that velocity is the estimate's
// plus the rate at which the remaining correction is caught up (time constant `blend`), clamped
// to `max_speed`. So a collision constraint that uses the velocity sees every motion of the
// obstacle beforehand; a new camera frame never makes it jump (only a (re)start does). A stale
// object stops where it is.
struct ObjectMotion {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  bool valid = false;  // false: the next step starts at the estimate
};

// One control step of `h` seconds ending at tracker time `now` (the same clock as observe()).
void followEstimate(ObjectMotion& m, const TrackedObject& o, double now, double h, const TrackerConfig& config);

class ObjectTracker {
 public:
  explicit ObjectTracker(TrackerConfig config = {}) : config_(config) {}
  const TrackerConfig& config() const { return config_; }

  // One observation of `name` at tracker time `now` [s] (monotonic). `stamp` is the capture time
  // on any clock, used for the velocity when consecutive stamps are consistent (0 < Δ ≤
  // reset_after); otherwise `now` is. Returns the filtered state; `appeared` is set when the
  // object is new or was stale.
  const TrackedObject& observe(const std::string& name, const Eigen::Isometry3d& X_WO, double now, double stamp,
                               bool* appeared = nullptr);
  // Mark objects not seen for stale_after as stale; their names are appended to `became_stale`.
  void update(double now, std::vector<std::string>& became_stale);
  const TrackedObject* find(const std::string& name) const;
  const std::map<std::string, TrackedObject>& objects() const { return objects_; }
  void forget(const std::string& name) { objects_.erase(name); }

 private:
  TrackerConfig config_;
  std::map<std::string, TrackedObject> objects_;
};

}  // namespace capstack::perception
