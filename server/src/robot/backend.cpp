#include "robot/backend.hpp"

#include "capstack/model/urdf_dynamics.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace capstack::server {
namespace {

using nlohmann::json;

// Servo defaults: the torque limit is reached at 0.1 rad of position error; damping with a 50 ms
// time constant against the stiffness; without a URDF effort limit, 200 N m/rad.
constexpr double kSaturationError = 0.1;        // [rad]
constexpr double kDampingTime = 0.05;           // [s]
constexpr double kStiffnessWithoutEffort = 200.0;  // [N m/rad]
constexpr double kArmature = 0.01;              // [kg m²]

double number(const json& v, const std::string& where) {
  if (!v.is_number()) throw std::invalid_argument(where + ": expected a number");
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw std::invalid_argument(where + ": must be finite");
  return x;
}

// A number for every joint, or {"default": x, "<joint>": x, ...}.
void perJoint(const json& section, const char* key, const model::RobotModel& model, const std::string& where, Eigen::VectorXd& out) {
  if (!section.contains(key)) return;
  const json& v = section[key];
  const std::string w = where + "." + key;
  if (v.is_number()) {
    out.setConstant(number(v, w));
    return;
  }
  if (!v.is_object()) throw std::invalid_argument(w + ": expected a number or {joint: number}");
  if (v.contains("default")) out.setConstant(number(v["default"], w + ".default"));
  for (const auto& [joint, x] : v.items()) {
    if (joint == "default") continue;
    const int i = model.qIndex(joint);
    if (i < 0) throw std::invalid_argument(w + ": unknown joint '" + joint + "'");
    out[i] = number(x, w + "." + joint);
  }
}

}  // namespace

BackendConfig loadBackendConfig(const std::string& scenario_path) {
  std::ifstream in(scenario_path);
  if (!in) throw std::invalid_argument(scenario_path + ": cannot open file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw std::invalid_argument(scenario_path + ": " + e.what());
  }
  BackendConfig c;
  const json robot = doc.is_object() ? doc.value("robot", json::object()) : json::object();
  if (robot.contains("backend")) {
    if (!robot["backend"].is_string()) throw std::invalid_argument(scenario_path + ": robot.backend: expected a string");
    c.backend = robot["backend"].get<std::string>();
    if (!isBackendName(c.backend))
      throw std::invalid_argument(scenario_path + ": robot.backend: unknown backend '" + c.backend + "' (" + kBackendNames + ")");
  }
  if (robot.contains("measurement_timeout")) {
    const double v = number(robot["measurement_timeout"], scenario_path + ": robot.measurement_timeout");
    if (!(v > 0.0 && v <= 10.0)) throw std::invalid_argument(scenario_path + ": robot.measurement_timeout: must be in (0, 10] s");
    c.measurement_timeout = v;
  }
  if (robot.contains("driver")) {
    const json& d = robot["driver"];
    const std::string where = scenario_path + ": robot.driver";
    if (!d.is_object()) throw std::invalid_argument(where + ": expected an object");
    for (const auto& [key, value] : d.items()) {
      if (key != "token") throw std::invalid_argument(where + ": unknown key '" + key + "' (token)");
      if (!value.is_string()) throw std::invalid_argument(where + ".token: expected a string");
      c.driver.token = value.get<std::string>();
    }
  }
  for (const auto& [key, field] : {std::pair{"tracking_limit", &MeasurementLimits::tracking},
                                   std::pair{"limit_tolerance", &MeasurementLimits::limit_tolerance}}) {
    if (!robot.contains(key)) continue;
    const double v = number(robot[key], scenario_path + ": robot." + key);
    if (!(v > 0.0)) throw std::invalid_argument(scenario_path + ": robot." + key + ": must be > 0");
    c.limits.*field = v;
  }
  if (robot.contains("mujoco")) {
    if (!robot["mujoco"].is_object()) throw std::invalid_argument(scenario_path + ": robot.mujoco: expected an object");
    c.mujoco = robot["mujoco"];
  }
  return c;
}

bool isBackendName(const std::string& name) { return name == "kinematic" || name == "mujoco" || name == "driver"; }

MujocoOptions mujocoOptions(const json& section, const model::RobotModel& model, const std::string& where) {
  static const char* const keys[] = {"timestep", "gravity", "kp", "kv", "effort", "armature", "bias_compensation", "inertia_feedforward", "detection_margin"};
  for (const auto& [key, value] : section.items()) {
    bool known = false;
    for (const char* k : keys) known = known || key == k;
    if (!known) throw std::invalid_argument(where + ": unknown key '" + key + "'");
  }
  const model::RobotDynamics dyn = model::loadUrdfDynamics(model);
  MujocoOptions o;
  auto& m = o.mjcf;
  const auto nq = static_cast<Eigen::Index>(model.nq);
  m.effort.resize(nq);
  for (int i = 0; i < model.nq; ++i) m.effort[i] = dyn.joints[static_cast<std::size_t>(model.q_joint[static_cast<std::size_t>(i)])].effort;
  perJoint(section, "effort", model, where, m.effort);
  m.kp.resize(nq);
  for (int i = 0; i < model.nq; ++i) m.kp[i] = std::isfinite(m.effort[i]) ? m.effort[i] / kSaturationError : kStiffnessWithoutEffort;
  perJoint(section, "kp", model, where, m.kp);
  m.kv = m.kp * kDampingTime;
  perJoint(section, "kv", model, where, m.kv);
  m.armature = Eigen::VectorXd::Constant(nq, kArmature);
  perJoint(section, "armature", model, where, m.armature);
  if (section.contains("timestep")) m.timestep = number(section["timestep"], where + ".timestep");
  if (!(m.timestep > 0.0)) throw std::invalid_argument(where + ".timestep: must be > 0");
  if (section.contains("gravity")) {
    const json& g = section["gravity"];
    if (!g.is_array() || g.size() != 3) throw std::invalid_argument(where + ".gravity: expected [x, y, z]");
    for (int k = 0; k < 3; ++k) m.gravity[k] = number(g[static_cast<std::size_t>(k)], where + ".gravity");
  }
  if (section.contains("detection_margin")) m.detection_margin = number(section["detection_margin"], where + ".detection_margin");
  if (m.detection_margin < 0.0) throw std::invalid_argument(where + ".detection_margin: must be >= 0");
  if (section.contains("bias_compensation")) {
    if (!section["bias_compensation"].is_boolean()) throw std::invalid_argument(where + ".bias_compensation: expected true or false");
    o.bias_compensation = section["bias_compensation"].get<bool>();
  }
  if (section.contains("inertia_feedforward")) {
    if (!section["inertia_feedforward"].is_boolean()) throw std::invalid_argument(where + ".inertia_feedforward: expected true or false");
    o.inertia_feedforward = section["inertia_feedforward"].get<bool>();
  }
  for (int i = 0; i < model.nq; ++i) {
    const std::string& j = model.q_names[static_cast<std::size_t>(i)];
    if (!(m.kp[i] > 0.0)) throw std::invalid_argument(where + ".kp." + j + ": must be > 0");
    if (!(m.kv[i] >= 0.0)) throw std::invalid_argument(where + ".kv." + j + ": must be >= 0");
    if (!(m.effort[i] > 0.0)) throw std::invalid_argument(where + ".effort." + j + ": must be > 0");
    if (!(m.armature[i] >= 0.0)) throw std::invalid_argument(where + ".armature." + j + ": must be >= 0");
  }
  return o;
}

std::unique_ptr<Robot> makeRobot(const std::string& backend, const BackendConfig& config, const controller::Controller& controller,
                                 double control_period) {
  if (backend == "kinematic") return std::make_unique<SimulatedRobot>();
  if (backend == "mujoco")
    return std::make_unique<MujocoRobot>(controller.model(), controller.collisions(),
                                         mujocoOptions(config.mujoco, controller.model(), "robot.mujoco"), control_period, controller.q());
  if (backend == "driver") {
    DriverConfig driver = config.driver;
    driver.stale_timeout = config.measurement_timeout;
    return std::make_unique<DriverRobot>(std::make_shared<DriverLink>(controller.model(), driver, 1.0 / control_period));
  }
  throw std::invalid_argument("unknown robot backend '" + backend + "' (" + kBackendNames + ")");
}

}  // namespace capstack::server
