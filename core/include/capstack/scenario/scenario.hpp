#pragma once
// A scenario file (docs/configuration.md) names the robot (URDF, capsule file, SRDF), the
// collision parameters, the home configuration, the initial stack and objects. Paths are relative
// to the scenario file.

#include "capstack/collision/collision_matrix.hpp"
#include "capstack/controller/controller.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/scenario/skeleton_setup.hpp"

#include <nlohmann/json.hpp>

#include <memory>
#include <string>

namespace capstack::scenario {

struct Scenario {
  std::string name;
  std::string path;  // the scenario file
  model::RobotModel model;
  collision::CollisionSetup collision;
  nlohmann::json pair_overrides = nlohmann::json::array();  // [{a, b, d_s?, d_i?, epsilon?, enabled?}]
  Eigen::VectorXd home;
  nlohmann::json stack = nlohmann::json::array();    // levels: arrays of task specs
  nlohmann::json objects = nlohmann::json::array();  // [{name, shape, position, orientation?, velocity?}]
  std::vector<std::string> notes;                    // e.g. meshes skipped when deriving capsules
  SkeletonSetup skeleton;                            // the "skeleton" section (defaults when absent)
};

// Throws model::ModelError naming the file and field on any error.
Scenario loadScenario(const std::string& path);
Scenario parseScenario(const nlohmann::json& doc, const std::string& path);

// Build the controller: collision matrix with overrides, home configuration, stack, objects.
// Throws model::ModelError / std::invalid_argument on invalid content (ModelError naming the file
// and stack level for a bad task spec).
std::unique_ptr<controller::Controller> buildController(const Scenario& scenario,
                                                        controller::ControllerOptions options = {});

// Object shape from {"type": "sphere"|"box"|"capsule", radius|size|radius+length}.
geometry::Shape parseShape(const nlohmann::json& j, const std::string& where);
nlohmann::json shapeToJson(const geometry::Shape& shape);

// Apply {d_s?, d_i?, epsilon?, enabled?} to one pair; throws std::invalid_argument when invalid.
void updatePairParams(collision::CollisionMatrix& collisions, int pair, const nlohmann::json& params,
                      const std::string& where);

}  // namespace capstack::scenario
