// capstack-fit: capsules fitted to a URDF's collision geometry (meshes included), written as a
// capsule file for review, with per-link capsule/hull volume; optionally disabled pairs as an SRDF.
#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/pair_generation.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/fitting/capsule_cache.hpp"
#include "capstack/model/robot_model.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <string>

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: capstack-fit ROBOT.urdf [options]\n"
               "  -p, --package NAME=DIR   directory of package://NAME (repeatable; else ROS_PACKAGE_PATH)\n"
               "  -o, --output FILE        write the capsule file (capstack.capsules/1)\n"
               "  --max-capsules K         capsules per mesh element (default 3)\n"
               "  --split-ratio R          split while capsule volume > R x hull volume (default 1.6)\n"
               "  --min-gain G             a split must save this share of the volume (default 0.15)\n"
               "  --no-cache               fit every mesh (default: cache in %s)\n"
               "  --srdf FILE              disabled pairs already known (checked against home)\n"
               "  --write-srdf FILE        generate disabled pairs (MoveIt's rules) and write them\n"
               "  --samples N              random configurations for --write-srdf (default 10000)\n"
               "  --d-s D                  safety distance for the home check (default 0.03 m)\n",
               capstack::fitting::defaultCacheDir().c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace capstack;
  std::string urdf, output, srdf_in, srdf_out;
  model::PackageMap packages;
  collision::DeriveOptions options;
  options.cache_dir = fitting::defaultCacheDir();
  collision::PairGenerationOptions gen;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "capstack-fit: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    try {
      if (a == "-p" || a == "--package") {
        const std::string v = value();
        const std::size_t eq = v.find('=');
        if (eq == std::string::npos || eq == 0) return usage();
        packages[v.substr(0, eq)] = v.substr(eq + 1);
      } else if (a == "-o" || a == "--output") output = value();
      else if (a == "--max-capsules") options.fit.max_capsules = std::stoi(value());
      else if (a == "--split-ratio") options.fit.split_ratio = std::stod(value());
      else if (a == "--min-gain") options.fit.min_gain = std::stod(value());
      else if (a == "--no-cache") options.cache_dir.clear();
      else if (a == "--srdf") srdf_in = value();
      else if (a == "--write-srdf") srdf_out = value();
      else if (a == "--samples") gen.samples = std::stoi(value());
      else if (a == "--d-s") gen.home_distance = std::stod(value());
      else if (a == "-h" || a == "--help") return usage();
      else if (!a.empty() && a[0] == '-') return usage();
      else if (urdf.empty()) urdf = a;
      else return usage();
    } catch (const std::exception&) {
      std::fprintf(stderr, "capstack-fit: %s: not a number\n", a.c_str());
      return 2;
    }
  }
  if (urdf.empty() || options.fit.max_capsules < 1 || !(options.fit.split_ratio >= 1.0) || gen.samples < 0) return usage();

  try {
    const model::RobotModel m = model::loadUrdfFile(urdf, packages);
    const auto t0 = std::chrono::steady_clock::now();
    const collision::DerivedCapsules d = collision::capsulesFromCollisionGeometry(m, options);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

    std::printf("%s: %zu links, %zu capsules (%zu mesh elements) in %.3f s\n", urdf.c_str(), m.links.size(), d.capsules.size(),
                d.meshes.size(), seconds);
    std::printf("%-24s %8s %12s %12s %8s\n", "link", "capsules", "capsule[l]", "hull[l]", "ratio");
    std::map<std::string, collision::MeshFitReport> by_link;
    for (const auto& r : d.meshes) {
      auto& s = by_link[r.link];
      s.capsules += r.capsules;
      s.capsule_volume += r.capsule_volume;
      s.hull_volume += r.hull_volume;
      s.from_cache = s.from_cache || r.from_cache;
    }
    for (const auto& l : m.links) {
      const auto it = by_link.find(l.name);
      if (it == by_link.end()) continue;
      const auto& s = it->second;
      std::printf("%-24s %8d %12.3f %12.3f %8.2f%s\n", l.name.c_str(), s.capsules, 1e3 * s.capsule_volume, 1e3 * s.hull_volume,
                  s.capsule_volume / s.hull_volume, s.from_cache ? "  (cached)" : "");
    }
    if (!output.empty()) {
      std::ofstream out(output);
      out << collision::capsuleFileJson(d.capsules, m);
      if (!out) throw model::ModelError(output + ": cannot write");
      std::printf("wrote %s\n", output.c_str());
    }

    const Eigen::VectorXd home = m.neutralConfiguration();
    std::vector<collision::LinkPair> disabled;
    if (!srdf_in.empty()) disabled = collision::loadSrdfDisabledPairs(srdf_in);
    if (!srdf_out.empty()) {
      const auto g0 = std::chrono::steady_clock::now();
      disabled = collision::generateDisabledPairs(m, d.capsules, home, gen);
      const double gs = std::chrono::duration<double>(std::chrono::steady_clock::now() - g0).count();
      std::map<std::string, int> reasons;
      for (const auto& p : disabled) ++reasons[p.reason];
      std::printf("disabled pairs (%d samples, %.3f s):", gen.samples, gs);
      for (const auto& [r, n] : reasons) std::printf(" %s %d", r.c_str(), n);
      std::printf("\n");
      std::ofstream out(srdf_out);
      out << collision::srdfWithDisabledPairs(m.name, disabled);
      if (!out) throw model::ModelError(srdf_out + ": cannot write");
      std::printf("wrote %s\n", srdf_out.c_str());
    }
    const auto inside = collision::pairsInsideAtHome(m, d.capsules, disabled, home, gen.home_distance);
    for (const auto& p : inside)
      std::printf("warning: pair %s is %.4f m apart at home, inside d_s %.3f m\n", p.name.c_str(), p.distance, gen.home_distance);
    return 0;
  } catch (const model::ModelError& e) {
    std::fprintf(stderr, "capstack-fit: %s\n", e.what());
    return 1;
  }
}
