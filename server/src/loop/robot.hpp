#pragma once
// The robot behind the control loop. Each tick the loop asks the robot for its measured joint
// positions (a real driver), runs the controller, then hands the robot the commanded positions
// and velocities. The simulated kinematic robot measures nothing: the controller's own
// integration q += q̇ Δt is the simulation. The backends are in server/src/robot/.

#include "capstack/collision/collision_matrix.hpp"

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <string>
#include <vector>

namespace capstack::server {

class Robot {
 public:
  virtual ~Robot() = default;
  virtual std::string name() const = 0;
  // True for a simulation: reset and set_joint_positions are allowed (and call place()).
  virtual bool simulated() const = 0;
  // Called before every tick on the control thread. Fill q (size nq, preallocated) with the
  // measured joint positions and return true, or return false to keep the controller's q.
  // Must not block for long: it runs inside the control period.
  virtual bool read(Eigen::VectorXd& q) = 0;
  // Called after every tick with the controller's new q and q̇ (q̇ = 0 while held).
  virtual void write(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) = 0;
  // A simulation: put the robot at q at rest (reset, set_joint_positions).
  virtual void place(const Eigen::VectorXd& /*q*/) {}
  // Before write(): the obstacles as the controller sees them (a simulation moves its own).
  virtual void syncObjects(const collision::CollisionMatrix& /*collisions*/) {}
  // The measured joint velocities of the last read(), when the backend measures them.
  virtual const Eigen::VectorXd* measuredVelocity() const { return nullptr; }
  // True when read() delivers measurements: the loop then holds the robot when none came for
  // longer than the measurement timeout (robot fault measurement_stale).
  virtual bool measures() const { return false; }
  // A measuring backend's own reason why its measurement cannot be trusted now (a static string,
  // the robot fault's cause, e.g. "driver_disconnected"), nullptr: none.
  virtual const char* measurementFault() const { return nullptr; }
  // Events for the operators the backend has queued (control thread; must not wait). `into` is
  // empty on entry.
  virtual void takeEvents(std::vector<nlohmann::json>& /*into*/) {}
};

class SimulatedRobot final : public Robot {
 public:
  std::string name() const override { return "simulated kinematic robot"; }
  bool simulated() const override { return true; }
  bool read(Eigen::VectorXd& /*q*/) override { return false; }
  void write(const Eigen::VectorXd& /*q*/, const Eigen::VectorXd& /*qdot*/) override {}
};

}  // namespace capstack::server
