#pragma once
// The `mujoco` backend: capstack's model as a MuJoCo physics simulation (docs/configuration.md,
// "Robot backends"). Each control tick write() hands the servos the commanded q and q̇ and steps
// the physics for one control period (substeps of at most 1 ms); read() returns the simulated
// joint positions, which close the loop. The obstacles follow the collision matrix's objects as
// mocap bodies.

#include "loop/robot.hpp"
#include "robot/mjcf_writer.hpp"

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

struct mjModel_;
struct mjData_;

namespace capstack::server {

struct MujocoOptions {
  MjcfOptions mjcf;
  // Feed the servos MuJoCo's bias forces (gravity, Coriolis) as a torque feed-forward, as a
  // robot's joint controller compensates gravity; false: the servo alone holds the arm up.
  bool bias_compensation = true;
  // Feed the inertia forward: M(q) q̈_c with q̈_c the commanded acceleration of the tick
  // ((q̇_c − previous q̇_c)/period), as a servo drive's acceleration feed-forward does; false:
  // the servo's error alone accelerates the links.
  bool inertia_feedforward = true;
};

// Figures since construction (or resetStats()), for tests and the benchmark.
struct MujocoStats {
  // Largest |servo force demanded before the clamp| / effort limit over all servos and substeps:
  // above 1 means a servo saturated.
  double max_effort_ratio = 0.0;
  int max_effort_joint = -1;  // q index
  std::uint64_t saturated_substeps = 0;
  std::uint64_t substeps = 0;
  bool finite = true;  // every qpos and qvel finite, and MuJoCo never reset the state on bad accelerations
};

class MujocoRobot final : public Robot {
 public:
  // Loads the MJCF written from the model (throws std::runtime_error with MuJoCo's message when
  // it does not compile) and places the simulation at q0 at rest.
  MujocoRobot(const model::RobotModel& model, const collision::CollisionMatrix& collisions, const MujocoOptions& options,
              double control_period, const Eigen::VectorXd& q0);
  ~MujocoRobot() override;
  MujocoRobot(const MujocoRobot&) = delete;
  MujocoRobot& operator=(const MujocoRobot&) = delete;

  std::string name() const override;
  bool simulated() const override { return true; }
  bool measures() const override { return true; }
  bool read(Eigen::VectorXd& q) override;
  void write(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) override;
  void place(const Eigen::VectorXd& q) override;
  void syncObjects(const collision::CollisionMatrix& collisions) override;
  const Eigen::VectorXd* measuredVelocity() const override { return &qdot_; }

  const std::string& mjcf() const { return mjcf_; }
  const mjModel_* mjModel() const { return m_; }
  const mjData_* mjData() const { return d_; }
  int substeps() const { return substeps_; }
  const MujocoStats& stats() const { return stats_; }
  void resetStats() { stats_ = {}; }
  // MuJoCo ids, per q index: the joint's qpos and dof addresses and its servo.
  const std::vector<int>& qposAddress() const { return qpos_; }
  // Per capsule and per object slot: the geom id.
  const std::vector<int>& capsuleGeoms() const { return capsule_geom_; }
  const std::vector<int>& objectGeoms() const { return object_geom_; }

 private:
  void step(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot);

  const model::RobotModel& model_;
  MujocoOptions options_;
  std::string mjcf_;
  mjModel_* m_ = nullptr;
  mjData_* d_ = nullptr;
  int substeps_ = 1;
  std::vector<int> qpos_, dof_, actuator_, capsule_geom_, object_geom_, object_body_, object_shape_;
  Eigen::VectorXd qdot_, qdot_command_;
  std::vector<double> qacc_command_, inertia_force_;  // per MuJoCo dof
  double period_ = 0.0;
  int bad_qacc_warnings_ = 0;
  MujocoStats stats_;
};

}  // namespace capstack::server
