#include "capstack/scenario/scenario.hpp"

#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/pair_generation.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/model/joint_locking.hpp"
#include "capstack/scenario/json_values.hpp"
#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/task_factory.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace capstack::scenario {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

collision::PairParams pairParams(const json& j, collision::PairParams p, const std::string& where) {
  if (j.is_null()) return p;
  if (!j.is_object()) throw std::invalid_argument(where + ": expected {d_s, d_i, epsilon}");
  p.d_s = numberOr(j, "d_s", p.d_s, where);
  p.d_i = numberOr(j, "d_i", p.d_i, where);
  p.epsilon = numberOr(j, "epsilon", p.epsilon, where);
  p.enabled = boolOr(j, "enabled", p.enabled, where);
  if (p.d_i <= p.d_s) throw std::invalid_argument(where + ": d_i must exceed d_s");
  if (p.epsilon <= 0.0) throw std::invalid_argument(where + ": epsilon must be > 0");
  return p;
}

// robot.acceleration_limits: one number for every joint, or {"default": a, "<joint>": a, ...}.
void applyAccelerationLimits(const json& j, model::RobotModel& m, const std::string& where) {
  auto positive = [&](const json& v, const std::string& field) {
    const double a = number(v, field);
    if (!(a > 0.0)) throw std::invalid_argument(field + ": must be > 0 [rad/s² or m/s²]");
    return a;
  };
  if (j.is_number()) {
    m.a_max.setConstant(positive(j, where));
    return;
  }
  if (!j.is_object()) throw std::invalid_argument(where + ": expected a number or {\"default\": a, joint: a}");
  if (j.contains("default")) m.a_max.setConstant(positive(j["default"], where + ".default"));
  for (const auto& [joint, value] : j.items()) {
    if (joint == "default") continue;
    const int i = m.qIndex(joint);
    if (i < 0) throw std::invalid_argument(where + ": unknown joint '" + joint + "'");
    m.a_max[i] = positive(value, where + "." + joint);
  }
}

// The "skeleton" section: given, its links must be the model's (the field named); absent, the
// defaults when the model has their links, else mapped onto two arm chains, else disabled.
void setUpSkeleton(const json& doc, Scenario& s) {
  const model::RobotModel& m = s.model;
  auto& r = s.skeleton.retarget;
  auto fields = [&]() {
    return std::vector<std::pair<std::string, const std::string*>>{
        {"torso", &r.torso_link},          {"head", &r.head_link},          {"left.shoulder", &r.left.shoulder},
        {"left.elbow", &r.left.elbow},     {"left.wrist", &r.left.wrist},   {"right.shoulder", &r.right.shoulder},
        {"right.elbow", &r.right.elbow},   {"right.wrist", &r.right.wrist}};
  };
  if (doc.contains("skeleton")) {
    if (doc["skeleton"].is_null() || doc["skeleton"] == false) {
      s.skeleton.enabled = false;
      s.skeleton.disabled_reason = "the scenario's skeleton section is " + doc["skeleton"].dump();
      return;
    }
    s.skeleton = parseSkeletonSetup(doc["skeleton"], s.skeleton, "skeleton");
    if (!s.skeleton.enabled) return;
    for (const auto& [field, link] : fields())
      if (m.linkIndex(*link) < 0) throw std::invalid_argument("skeleton.links." + field + ": unknown link '" + *link + "'");
    return;
  }
  bool defaults_fit = true;
  for (const auto& [field, link] : fields()) defaults_fit = defaults_fit && m.linkIndex(*link) >= 0;
  if (defaults_fit) return;
  std::vector<std::string> tips;
  for (const auto& t : detectChainTips(m)) tips.push_back(t.link);
  const SkeletonMapping mapped = mapSkeletonOntoChains(m, tips, s.home);
  if (mapped.links) {
    r.torso_link = mapped.links->torso_link;
    r.head_link = mapped.links->head_link;
    r.left = mapped.links->left;
    r.right = mapped.links->right;
    s.notes.push_back("skeleton: no section; mapped onto the arms ending at '" + mapped.left_tip + "' (left) and '" +
                      mapped.right_tip + "' (right), torso '" + r.torso_link + "' (needs a multi_point task '" +
                      s.skeleton.task + "')");
    return;
  }
  s.skeleton.enabled = false;
  s.skeleton.disabled_reason = "no skeleton section, and " + mapped.reason;
  s.notes.push_back("skeleton: disabled (" + s.skeleton.disabled_reason + ")");
}

std::string resolve(const std::string& base_dir, const std::string& rel) {
  const fs::path p(rel);
  return p.is_absolute() ? rel : (fs::path(base_dir) / p).lexically_normal().string();
}

}  // namespace

geometry::Shape parseShape(const json& j, const std::string& where) {
  const std::string type = string(j, "type", where);
  if (type == "sphere") {
    const double r = number(j.value("radius", json()), where + ".radius");
    if (r <= 0.0) throw std::invalid_argument(where + ".radius: must be > 0");
    return geometry::Sphere{r};
  }
  if (type == "capsule") {
    const double r = number(j.value("radius", json()), where + ".radius");
    const double l = number(j.value("length", json()), where + ".length");
    if (r <= 0.0 || l < 0.0) throw std::invalid_argument(where + ": capsule needs radius > 0 and length >= 0");
    return geometry::Capsule{r, l};
  }
  if (type == "box") {
    const Eigen::Vector3d size = vec3(j.value("size", json()), where + ".size");
    if ((size.array() <= 0.0).any()) throw std::invalid_argument(where + ".size: must be > 0");
    return geometry::Box{size};
  }
  throw std::invalid_argument(where + ": unknown shape type '" + type + "' (sphere, box, capsule)");
}

json shapeToJson(const geometry::Shape& shape) {
  if (const auto* s = std::get_if<geometry::Sphere>(&shape)) return {{"type", "sphere"}, {"radius", s->radius}};
  if (const auto* c = std::get_if<geometry::Capsule>(&shape)) return {{"type", "capsule"}, {"radius", c->radius}, {"length", c->length}};
  return {{"type", "box"}, {"size", toJson(std::get<geometry::Box>(shape).size)}};
}

void updatePairParams(collision::CollisionMatrix& collisions, int pair, const json& params, const std::string& where) {
  const collision::PairParams p = pairParams(params, collisions.params(pair), where);
  if (!collisions.setParams(pair, p)) throw std::invalid_argument(where + ": invalid parameters");
}

Scenario parseScenario(const json& doc, const std::string& path) {
  const std::string base = fs::path(path).parent_path().string();
  auto fail = [&](const std::string& what) -> model::ModelError { return model::ModelError(path + ": " + what); };
  try {
    if (!doc.is_object()) throw fail("expected a JSON object");
    Scenario s;
    s.path = path;
    s.name = doc.value("name", fs::path(path).stem().string());
    const json& robot = doc.value("robot", json::object());
    model::PackageMap packages;
    if (robot.contains("packages")) {
      if (!robot["packages"].is_object()) throw fail("robot.packages: expected {package: directory}");
      for (const auto& [pkg, dir] : robot["packages"].items()) {
        if (!dir.is_string()) throw fail("robot.packages." + pkg + ": expected a directory");
        packages[pkg] = resolve(base, dir.get<std::string>());
      }
    }
    if (robot.contains("package_path")) {  // ROS_PACKAGE_PATH-style, after robot.packages
      if (!robot["package_path"].is_array()) throw fail("robot.package_path: expected [directory, ...]");
      std::vector<std::string> dirs;
      for (const json& d : robot["package_path"]) {
        if (!d.is_string()) throw fail("robot.package_path: expected [directory, ...]");
        const std::string dir = resolve(base, d.get<std::string>());
        if (!fs::is_directory(dir)) throw fail("robot.package_path: '" + d.get<std::string>() + "' is not a directory");
        dirs.push_back(dir);
      }
      packages = packagesFromSearchPath(dirs, packages);
    }
    if (!robot.contains("urdf")) throw fail("robot.urdf: missing (the robot's URDF file)");
    try {
      s.model = model::loadUrdfFile(resolve(base, string(robot, "urdf", "robot")), packages);
    } catch (const model::ModelError& e) {
      throw fail(std::string("robot.urdf: ") + e.what());
    }
    if (robot.contains("acceleration_limits"))
      applyAccelerationLimits(robot["acceleration_limits"], s.model, "robot.acceleration_limits");
    // robot.locked_joints {joint: value} / robot.active_joints [joint, ...] (the others locked at home).
    std::map<std::string, double> locked;
    if (robot.contains("locked_joints")) {
      if (!robot["locked_joints"].is_object()) throw fail("robot.locked_joints: expected {joint: value}");
      for (const auto& [joint, value] : robot["locked_joints"].items()) locked[joint] = number(value, "robot.locked_joints." + joint);
    }
    if (robot.contains("active_joints")) {
      if (!robot["active_joints"].is_array()) throw fail("robot.active_joints: expected [joint, ...]");
      if (robot.contains("locked_joints")) throw fail("robot: give locked_joints or active_joints, not both");
      std::set<std::string> active;
      for (const json& j : robot["active_joints"]) {
        if (!j.is_string() || s.model.qIndex(j.get<std::string>()) < 0)
          throw fail("robot.active_joints: '" + j.dump() + "' is not a joint of the model");
        active.insert(j.get<std::string>());
      }
      const json& home = doc.value("home", json::object());
      const Eigen::VectorXd neutral = s.model.neutralConfiguration();
      for (int i = 0; i < s.model.nq; ++i) {
        const std::string& name = s.model.q_names[static_cast<std::size_t>(i)];
        if (active.count(name) != 0) continue;
        locked[name] = home.is_object() && home.contains(name) ? number(home[name], "home." + name) : neutral[i];
      }
    }
    try {
      model::lockJoints(s.model, locked);
    } catch (const model::ModelError& e) {
      throw fail(std::string("robot.") + (robot.contains("active_joints") ? "active_joints" : "locked_joints") + ": " + e.what());
    }
    if (robot.contains("capsules")) {
      s.collision.capsules = collision::loadCapsuleFile(resolve(base, string(robot, "capsules", "robot")), s.model);
    } else {
      collision::DerivedCapsules derived = collision::capsulesFromCollisionGeometry(s.model);
      s.collision.capsules = std::move(derived.capsules);
      s.notes = std::move(derived.notes);
    }
    if (robot.contains("srdf")) {
      try {
        s.collision.disabled = collision::loadSrdfDisabledPairs(resolve(base, string(robot, "srdf", "robot")));
      } catch (const model::ModelError& e) {
        throw fail(std::string("robot.srdf: ") + e.what());
      }
    }

    const json& col = doc.value("collision", json::object());
    s.collision.self_defaults = pairParams(col.value("self", json()), s.collision.self_defaults, "collision.self");
    s.collision.object_defaults = pairParams(col.value("objects", json()), s.collision.object_defaults, "collision.objects");
    s.collision.object_capacity = static_cast<int>(numberOr(col, "object_capacity", s.collision.object_capacity, "collision"));
    if (s.collision.object_capacity < 0 || s.collision.object_capacity > 64) throw fail("collision.object_capacity: must be 0..64");
    if (col.contains("pairs")) {
      if (!col["pairs"].is_array()) throw fail("collision.pairs: expected an array");
      s.pair_overrides = col["pairs"];
    }

    s.home = s.model.neutralConfiguration();
    if (doc.contains("home")) {
      const json& home = doc["home"];
      if (!home.is_object()) throw fail("home: expected {joint: position}");
      for (const auto& [joint, value] : home.items()) {
        const int i = s.model.qIndex(joint);
        if (i < 0 && locked.count(joint) != 0) {
          if (robot.contains("active_joints")) continue;  // its lock value
          throw fail("home: joint '" + joint + "' is locked (robot.locked_joints)");
        }
        if (i < 0) throw fail("home: unknown joint '" + joint + "'");
        s.home[i] = number(value, "home." + joint);
      }
    }
    // robot.generate_pairs: true or {"samples": N}: disabled pairs generated at load (MoveIt's
    // rules, collision/pair_generation.hpp) added to the SRDF's.
    if (robot.contains("generate_pairs")) {
      const json& g = robot["generate_pairs"];
      collision::PairGenerationOptions gen;
      gen.home_distance = s.collision.self_defaults.d_s;
      bool on = true;
      if (g.is_boolean()) on = g.get<bool>();
      else if (g.is_object()) {
        for (const auto& [k, v] : g.items())
          if (k != "samples") throw fail("robot.generate_pairs." + k + ": unknown field (samples)");
        if (g.contains("samples")) {
          if (!g["samples"].is_number_integer() || g["samples"].get<long long>() < 0 || g["samples"].get<long long>() > 1000000)
            throw fail("robot.generate_pairs.samples: expected an integer in [0, 1000000]");
          gen.samples = g["samples"].get<int>();
        }
      } else throw fail("robot.generate_pairs: expected true, false or {\"samples\": N}");
      if (on) {
        const auto generated = collision::generateDisabledPairs(s.model, s.collision.capsules, s.home, gen);
        s.collision.disabled.insert(s.collision.disabled.end(), generated.begin(), generated.end());
        s.notes.push_back("disabled pairs: " + std::to_string(generated.size()) + " generated over " + std::to_string(gen.samples) +
                          " samples (robot.generate_pairs)");
      }
    }
    // Pairs the collision constraint violates from the first tick: named, as a warning (docs/robots.md).
    for (const collision::PairAtHome& p :
         collision::pairsInsideAtHome(s.model, s.collision.capsules, s.collision.disabled, s.home, s.collision.self_defaults.d_s)) {
      char text[64];
      std::snprintf(text, sizeof text, "%.4f m apart at home, inside d_s %.3f m", p.distance, s.collision.self_defaults.d_s);
      s.notes.push_back("warning: self-collision pair '" + p.name + "' is " + text +
                        " (disable it in the SRDF, e.g. from capstack-fit --write-srdf, or change home)");
    }
    if (doc.contains("stack")) {
      if (!doc["stack"].is_array()) throw fail("stack: expected an array of levels");
      s.stack = doc["stack"];
    }
    if (doc.contains("objects")) {
      if (!doc["objects"].is_array()) throw fail("objects: expected an array");
      s.objects = doc["objects"];
    }
    setUpSkeleton(doc, s);
    return s;
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  } catch (const json::exception& e) {
    throw fail(e.what());
  }
}

Scenario loadScenario(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw model::ModelError(path + ": cannot open file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::parse_error& e) {
    throw model::ModelError(path + ": malformed JSON: " + e.what());
  }
  return parseScenario(doc, path);
}

std::unique_ptr<controller::Controller> buildController(const Scenario& s, controller::ControllerOptions options) {
  collision::CollisionMatrix collisions(s.model, s.collision);
  for (const json& o : s.pair_overrides) {
    const std::string where = "collision.pairs";
    const std::string a = string(o, "a", where), b = string(o, "b", where);
    const int k = collisions.findPair(a, b);
    if (k < 0) throw std::invalid_argument(where + ": no pair '" + a + "' / '" + b + "' in the collision matrix");
    updatePairParams(collisions, k, o, where + "." + a + "|" + b);
  }
  auto c = std::make_unique<controller::Controller>(s.model, std::move(collisions), options);
  c->setHome(s.home);
  c->setConfiguration(s.home);
  for (const json& o : s.objects) {
    const std::string name = string(o, "name", "objects");
    const std::string where = "objects." + name;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = vec3(o.value("position", json()), where + ".position");
    if (o.contains("orientation")) X.linear() = quat(o["orientation"], where + ".orientation").toRotationMatrix();
    const Eigen::Vector3d v = o.contains("velocity") ? vec3(o["velocity"], where + ".velocity") : Eigen::Vector3d::Zero();
    if (c->collisions().setObject(name, parseShape(o.value("shape", json()), where + ".shape"), X, v) < 0)
      throw std::invalid_argument(where + ": no free object slot (collision.object_capacity)");
  }
  for (std::size_t li = 0; li < s.stack.size(); ++li) {
    const json& level = s.stack[li];
    const json specs = level.is_array() ? level : json::array({level});
    bool first = true;
    for (const json& spec : specs) {
      std::shared_ptr<tasks::Task> task;
      try {
        task = makeTask(spec, *c);
      } catch (const std::invalid_argument& e) {  // a typo in the file: name the file and the level
        const std::string file = s.path.empty() ? std::string("scenario") : s.path;
        throw model::ModelError(file + ": stack[" + std::to_string(li) + "]: " + e.what());
      }
      if (first) c->stack().push(std::move(task));
      else c->stack().insert(std::move(task), c->stack().levelCount() - 1, true);
      first = false;
    }
  }
  return c;
}

}  // namespace capstack::scenario
