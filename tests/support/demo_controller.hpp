#pragma once
// Builds controllers on the bundled demo robot from its scenario file, with the stack, objects and
// collision parameters a test needs, written as the same JSON a user would write.
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/joint_tasks.hpp"
#include "test_paths.hpp"

#include <fstream>
#include <memory>

namespace capstack::test {

inline scenario::Scenario demoScenario() { return scenario::loadScenario(sourcePath("models/reemh/scenario.json")); }

inline tasks::FrameTask& frameTask(controller::Controller& c, const std::string& name) {
  auto* t = dynamic_cast<tasks::FrameTask*>(c.stack().find(name));
  if (t == nullptr) throw std::runtime_error("no frame task '" + name + "'");
  return *t;
}

// Switches the stall hold on (docs/tasks.md, "Resting against a constraint") for the frame tasks
// and the posture, with the settings the docs give as an example.
inline void enableStallHold(controller::Controller& c) {
  for (const auto& level : c.stack().levels())
    for (const auto& t : level) {
      if (auto* f = dynamic_cast<tasks::FrameTask*>(t.get())) f->setStall({0.005, 0.05}, {0.01, 0.05});
      if (auto* p = dynamic_cast<tasks::PostureTask*>(t.get())) p->setStall({0.01, 0.05});
    }
}

// Where tests write figures (CSV) and screenshots: $CAPSTACK_ARTIFACT_DIR or build/test-artifacts.
inline std::string artifactPath(const std::string& file) {
  const char* dir = std::getenv("CAPSTACK_ARTIFACT_DIR");
  const std::string d = dir != nullptr ? dir : sourcePath("build/test-artifacts");
  std::filesystem::create_directories(d);
  return d + "/" + file;
}

}  // namespace capstack::test
