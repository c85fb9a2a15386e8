#pragma once
// Robot backends chosen by configuration (docs/configuration.md, "Robot backends"): the scenario's
// robot.backend, overridden by the server's --backend flag.
//   kinematic — the controller's own integration (SimulatedRobot), the default;
//   mujoco    — MuJoCo physics (MujocoRobot), configured by the scenario's robot.mujoco;
//   driver    — an external process over capstack.driver.v1 (DriverRobot, docs/driver.md),
//               configured by the scenario's robot.driver.

#include "loop/robot.hpp"
#include "robot/driver_robot.hpp"
#include "robot/measurement_check.hpp"
#include "robot/mujoco_robot.hpp"

#include "capstack/controller/controller.hpp"

#include <nlohmann/json.hpp>

#include <memory>
#include <string>

namespace capstack::server {

struct BackendConfig {
  std::string backend = "kinematic";
  nlohmann::json mujoco = nlohmann::json::object();  // the robot.mujoco section
  MeasurementLimits limits;  // robot.tracking_limit, robot.limit_tolerance
  double measurement_timeout = 0.05;  // robot.measurement_timeout [s]
  DriverConfig driver;                // robot.driver (its stale_timeout: measurement_timeout)
};

inline constexpr const char* kBackendNames = "kinematic, mujoco, driver";
bool isBackendName(const std::string& name);

// The robot section's backend keys of a scenario file. Throws std::invalid_argument naming the
// file and key on an unknown backend or a malformed section.
BackendConfig loadBackendConfig(const std::string& scenario_path);
// robot.mujoco over the model's defaults: gains, torque limits, armature from the URDF.
MujocoOptions mujocoOptions(const nlohmann::json& section, const model::RobotModel& model, const std::string& where);

// backend: "kinematic", "mujoco" or "driver". The controller must outlive the robot.
std::unique_ptr<Robot> makeRobot(const std::string& backend, const BackendConfig& config, const controller::Controller& controller,
                                 double control_period);

}  // namespace capstack::server
