#include "loop/grippers.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace capstack::server {
namespace {

using nlohmann::json;

// The task specs of the scenario's stack (a level is one spec or an array of them).
std::vector<const json*> stackSpecs(const json& stack) {
  std::vector<const json*> specs;
  for (const json& level : stack)
    if (level.is_array()) {
      for (const json& spec : level) specs.push_back(&spec);
    } else {
      specs.push_back(&level);
    }
  return specs;
}

// A string field of a spec, "" when absent or not a string.
std::string text(const json& spec, const char* key) {
  if (!spec.is_object()) return {};
  const auto it = spec.find(key);
  return it != spec.end() && it->is_string() ? it->get_ref<const std::string&>() : std::string();
}

const json* specNamed(const std::vector<const json*>& specs, const std::string& name) {
  for (const json* s : specs)
    if (text(*s, "name") == name) return s;
  return nullptr;
}

double number(const json& v, const std::string& where) {
  if (!v.is_number() || !std::isfinite(v.get<double>())) throw std::invalid_argument(where + ": expected a finite number");
  return v.get<double>();
}

}  // namespace

GripperSetup parseGripperSetup(const json& section, const scenario::Scenario& s, const std::string& where) {
  if (!section.is_object()) throw std::invalid_argument(where + ": expected {hand task: {joints, posture?}}");
  const auto specs = stackSpecs(s.stack);
  std::string first_posture;
  for (const json* spec : specs)
    if (text(*spec, "type") == "posture") {
      first_posture = text(*spec, "name");
      break;
    }
  GripperSetup setup;
  for (const auto& [hand, entry] : section.items()) {
    const std::string w = where + "." + hand;
    if (!specNamed(specs, hand)) throw std::invalid_argument(w + ": no task '" + hand + "' in the stack");
    if (!entry.is_object()) throw std::invalid_argument(w + ": expected {joints: {joint: [open, closed]}, posture?}");
    for (const auto& [key, v] : entry.items())
      if (key != "joints" && key != "posture") throw std::invalid_argument(w + "." + key + ": unknown field (expected joints, posture)");
    Gripper g;
    g.hand = hand;
    if (entry.contains("posture")) {
      if (!entry["posture"].is_string()) throw std::invalid_argument(w + ".posture: expected a task name");
      g.posture = text(entry, "posture");
      const json* p = specNamed(specs, g.posture);
      if (!p || text(*p, "type") != "posture")
        throw std::invalid_argument(w + ".posture: '" + g.posture + "' is not a posture task of the stack");
    } else {
      if (first_posture.empty()) throw std::invalid_argument(w + ": the stack has no posture task to drive the gripper joints");
      g.posture = first_posture;
    }
    const auto found = entry.find("joints");
    if (found == entry.end() || !found->is_object() || found->empty()) throw std::invalid_argument(w + ".joints: expected {joint: [open, closed]}, at least one");
    for (const auto& [name, range] : found->items()) {
      const std::string jw = w + ".joints." + name;
      GripperJoint j;
      j.name = name;
      j.q_index = s.model.qIndex(name);
      if (j.q_index < 0) throw std::invalid_argument(jw + ": not a joint of the model (or a locked one)");
      if (!range.is_array() || range.size() != 2) throw std::invalid_argument(jw + ": expected [open, closed]");
      j.open = number(range[0], jw + "[0]");
      j.closed = number(range[1], jw + "[1]");
      const double lo = s.model.q_lower[j.q_index], hi = s.model.q_upper[j.q_index];
      for (const double q : {j.open, j.closed})
        if (q < lo || q > hi)
          throw std::invalid_argument(jw + ": " + std::to_string(q) + " is outside the joint's limits [" + std::to_string(lo) + ", " +
                                      std::to_string(hi) + "]");
      g.joints.push_back(j);
    }
    setup.push_back(std::move(g));
  }
  return setup;
}

GripperSetup loadGripperSetup(const scenario::Scenario& s) {
  std::ifstream in(s.path);
  if (!in) throw std::invalid_argument(s.path + ": cannot open file");
  json doc;
  try {
    doc = json::parse(in);
  } catch (const json::exception& e) {
    throw std::invalid_argument(s.path + ": " + e.what());
  }
  if (!doc.is_object() || !doc.contains("grippers")) return {};
  return parseGripperSetup(doc["grippers"], s, s.path + ": grippers");
}

const Gripper* findGripper(const GripperSetup& setup, const std::string& hand) {
  for (const auto& g : setup)
    if (g.hand == hand) return &g;
  return nullptr;
}

}  // namespace capstack::server
