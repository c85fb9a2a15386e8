// capstack-init: a scenario written from a URDF (docs/robots.md, "4. The scenario"), checked by
// loading it as the server does.
#include "capstack/model/robot_model.hpp"
#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/scenario.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: capstack-init ROBOT.urdf [options]\n"
               "  --srdf FILE              disabled pairs, group_state home, end effectors (else pairs generated at load)\n"
               "  --capsules FILE          a capsule file (robot.capsules; else fitted to the collision geometry at load)\n"
               "  --tips LINK,LINK         links that get pose tasks (default: the SRDF's end effectors, else detected)\n"
               "  --group-state NAME       the SRDF group_state used as home (default: the first one)\n"
               "  -p, --package NAME=DIR   directory of package://NAME (repeatable; written as robot.packages)\n"
               "  --package-path DIR       a ROS_PACKAGE_PATH-style directory (repeatable; robot.package_path)\n"
               "  -o, --output FILE        the scenario file (default: <robot>.scenario.json here)\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace capstack;
  namespace fs = std::filesystem;
  std::string urdf, output;
  scenario::InitOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "capstack-init: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--srdf") options.srdf = value();
    else if (a == "--capsules") options.capsules = value();
    else if (a == "--tips") {
      const std::string v = value();
      for (std::size_t at = 0; at <= v.size();) {
        const std::size_t comma = std::min(v.find(',', at), v.size());
        if (comma == at) return usage();
        options.tips.push_back(v.substr(at, comma - at));
        at = comma + 1;
      }
    } else if (a == "--group-state") options.group_state = value();
    else if (a == "-p" || a == "--package") {
      const std::string v = value();
      const std::size_t eq = v.find('=');
      if (eq == std::string::npos || eq == 0) return usage();
      options.packages[v.substr(0, eq)] = v.substr(eq + 1);
    } else if (a == "--package-path") options.package_path.push_back(value());
    else if (a == "-o" || a == "--output") output = value();
    else if (a == "-h" || a == "--help") return usage();
    else if (!a.empty() && a[0] == '-') return usage();
    else if (urdf.empty()) urdf = a;
    else return usage();
  }
  if (urdf.empty()) return usage();
  if (output.empty()) output = fs::path(urdf).stem().string() + ".scenario.json";
  options.scenario_dir = fs::absolute(output).parent_path().string();

  try {
    const scenario::InitResult made = scenario::initScenario(urdf, options);
    std::string tips;
    for (const auto& t : made.tips) tips += (tips.empty() ? "" : ", ") + t;
    std::printf("pose tasks on %s (%s)\nhome: %s\n", tips.empty() ? "no tip" : tips.c_str(), made.tips_from.c_str(), made.home_from.c_str());
    for (const auto& n : made.notes) std::printf("note: %s\n", n.c_str());
    // Load it as the server will: a scenario that does not load is not written.
    const scenario::Scenario s = scenario::parseScenario(made.scenario, output);
    auto controller = scenario::buildController(s);
    for (const auto& n : s.notes) std::printf("%s%s\n", n.starts_with("warning: ") ? "" : "note: ", n.c_str());
    std::printf("robot '%s': %d joints, %zu links, %zu capsules, %d self pairs; %d stack levels\n", s.model.name.c_str(), s.model.nq,
                s.model.links.size(), controller->collisions().capsules().size(), controller->collisions().selfPairCount(),
                controller->stack().levelCount());
    std::ofstream out(output);
    out << made.scenario.dump(2) << "\n";
    if (!out) throw model::ModelError(output + ": cannot write");
    std::printf("wrote %s\n", output.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-init: %s\n", e.what());
    return 1;
  }
}
