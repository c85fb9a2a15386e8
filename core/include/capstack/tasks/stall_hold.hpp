#pragma once
// Rest against a constraint: the part of a task's error that a constraint keeps the robot from
// reducing stops pushing once the frame has stalled (docs/tasks.md, "Resting against a constraint").
//
// A target inside an obstacle (or the other arm, or past a joint limit) leaves the task with an
// error its reference keeps pushing into the higher-priority constraints at full speed; the
// lexicographic least squares then keeps finding first-order descent directions along the curved
// constraint surfaces, and the joints creep and vibrate at their acceleration limits although the
// hand makes no progress. When the task has moved towards its reference slower than `speed` for
// `time` while the reference asks for more than twice that, the error at that moment becomes an *offset*: the
// reference follows  e − offset,  so the frame holds where it stopped and still follows every
// motion of the target relative to there. Moving the target by a distance s shrinks the offset by
// s (towards zero, keeping its direction), so a target moved back into reach is reached exactly;
// a target still out of reach stalls again. Held ticks (a zero command) never count as a stall.
// Off by default (speed 0): a hand sliding round an obstacle towards a target behind it also makes
// little progress towards it and would be held there (docs/tasks.md).
// Any error vector (a frame's linear [m] or angular [rad] part, a posture's joints); sized at
// construction, no allocation per tick.

#include <Eigen/Core>

#include <cmath>

namespace capstack::tasks {

struct StallSettings {
  double speed = 0.0;  // moving towards the reference slower than this counts as stalled [m/s or rad/s]; 0 = never
  double time = 0.05;  // for this long [s]
  bool valid() const { return std::isfinite(speed) && speed >= 0.0 && std::isfinite(time) && time > 0.0; }
  bool on() const { return speed > 0.0; }
};

class StallHold {
 public:
  explicit StallHold(Eigen::Index size = 3) : offset_(Eigen::VectorXd::Zero(size)) {}

  // One tick: `e` the whole error now, `moved` the task's displacement since the last tick in the
  // same space, `released` how far the offset shrinks this tick (how far the target moved), `gain`
  // the task's gain, `commanding` false on a tick after a held (zero) command. Writes the error the
  // reference should use to `e_ref` (same size as e).
  void update(const Eigen::Ref<const Eigen::VectorXd>& e, const Eigen::Ref<const Eigen::VectorXd>& moved, double released,
              double gain, bool commanding, double dt, const StallSettings& s, Eigen::Ref<Eigen::VectorXd> e_ref);
  const Eigen::VectorXd& offset() const { return offset_; }
  bool holding() const { return offset_.squaredNorm() > 0.0; }
  void reset() { offset_.setZero(), stalled_for_ = 0.0; }

 private:
  Eigen::VectorXd offset_;
  double stalled_for_ = 0.0;
};

}  // namespace capstack::tasks
