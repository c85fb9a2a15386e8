// capstack-tag-sequence: render synthetic camera frames of an AprilTag moving along a straight path
// (by default from in front of the right wrist towards it) through a camera of a scenario, and write
// DIR/frames/*.png, DIR/recording.jsonl (the recording format of docs/clients.md: image records) and
// DIR/truth.jsonl (the object's true world position per frame). docs/markers.md.
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/perception/perception_config.hpp"
#include "capstack/perception/tag_render.hpp"
#include "capstack/scenario/json_values.hpp"
#include "capstack/scenario/scenario.hpp"

#include <opencv2/imgcodecs.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>

using namespace capstack;
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const char* kUsage =
    "usage: capstack-tag-sequence --scenario FILE --camera NAME --out DIR [options]\n"
    "  --frames N          number of frames (default 60)\n"
    "  --fps F             frame rate of the recording (default 10)\n"
    "  --tag ID            tag id (default: the first obstacle of the object map)\n"
    "  --from X,Y,Z        the object's start position in the world [m]\n"
    "                      (default: 0.35 m in front of and 0.15 m beside the right wrist at home)\n"
    "  --to X,Y,Z          its end position (default: the right wrist at home)\n"
    "  --link LINK         the link --from/--to default around (default arm_right_tool_link)\n"
    "  --tilt DEG          tilt of the tag about its x axis away from frontal (default 20)\n"
    "  --noise SIGMA       image noise [grey levels] (default 2)\n"
    "  --seed N            noise seed (default 1)\n";

Eigen::Vector3d parseVec(const std::string& s, const char* flag) {
  Eigen::Vector3d v;
  char c1 = 0, c2 = 0;
  std::istringstream in(s);
  if (!(in >> v.x() >> c1 >> v.y() >> c2 >> v.z()) || c1 != ',' || c2 != ',')
    throw std::invalid_argument(std::string(flag) + ": expected X,Y,Z");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, camera_name, out_dir, link = "arm_right_tool_link";
  int frames = 60, tag = -1;
  unsigned long long seed = 1;
  double fps = 10.0, tilt_deg = 20.0, noise = 2.0;
  std::optional<Eigen::Vector3d> from, to;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "--help" || a == "-h") {
        std::fputs(kUsage, stdout);
        return 0;
      }
      if (i + 1 >= argc) throw std::invalid_argument(a + ": missing value");
      const std::string v = argv[++i];
      if (a == "--scenario") scenario_path = v;
      else if (a == "--camera") camera_name = v;
      else if (a == "--out") out_dir = v;
      else if (a == "--frames") frames = std::stoi(v);
      else if (a == "--fps") fps = std::stod(v);
      else if (a == "--tag") tag = std::stoi(v);
      else if (a == "--from") from = parseVec(v, "--from");
      else if (a == "--to") to = parseVec(v, "--to");
      else if (a == "--link") link = v;
      else if (a == "--tilt") tilt_deg = std::stod(v);
      else if (a == "--noise") noise = std::stod(v);
      else if (a == "--seed") seed = std::stoull(v);
      else throw std::invalid_argument("unknown option " + a);
    }
    if (scenario_path.empty() || out_dir.empty()) throw std::invalid_argument("--scenario and --out are required");
    if (frames < 1 || frames > 100000 || !(fps > 0.0)) throw std::invalid_argument("--frames must be >= 1 and --fps > 0");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-tag-sequence: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    const scenario::Scenario s = scenario::loadScenario(scenario_path);
    const perception::PerceptionConfig config = perception::loadPerceptionConfig(scenario_path, s.model);
    if (config.cameras.empty()) throw std::invalid_argument(scenario_path + ": no perception.cameras");
    const perception::CameraConfig* camera = camera_name.empty() ? &config.cameras.front() : config.camera(camera_name);
    if (!camera) throw std::invalid_argument("no camera '" + camera_name + "' in " + scenario_path);
    const perception::ObjectSpec* object = nullptr;
    if (tag < 0) {
      for (const auto& o : config.objects)
        if (o.role == perception::Role::Obstacle) {
          object = &o;
          break;
        }
      if (!object) throw std::invalid_argument("no obstacle in the object map: give --tag");
      tag = object->tag;
    } else {
      object = config.objectForTag(tag);
    }
    kinematics::KinematicsData kin(s.model);
    kinematics::forwardKinematics(s.model, kin, s.home);
    const int li = s.model.linkIndex(link);
    if (li < 0 && (!from || !to)) throw std::invalid_argument("unknown link '" + link + "'");
    const Eigen::Isometry3d X_WC = perception::cameraPose(*camera, &kin);
    if (li >= 0) {
      const Eigen::Vector3d p = kin.X_WL[static_cast<std::size_t>(li)].translation();
      if (!to) to = p;
      if (!from) from = p + Eigen::Vector3d(0.35, -0.15, 0.0);
    }
    // The tag faces the camera (parallel to the image plane), tilted about its x axis.
    Eigen::Matrix3d R_WT = X_WC.linear() * Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal();
    R_WT = R_WT * Eigen::AngleAxisd(tilt_deg * M_PI / 180.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
    const Eigen::Isometry3d X_TO = object ? object->X_TO : Eigen::Isometry3d::Identity();

    fs::create_directories(fs::path(out_dir) / "frames");
    std::ofstream rec(fs::path(out_dir) / "recording.jsonl"), truth(fs::path(out_dir) / "truth.jsonl");
    const double created = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    rec << json{{"recording", "capstack"}, {"version", 1}, {"created", created},
                {"description", "capstack-tag-sequence: tag " + std::to_string(tag) + " seen by camera '" + camera->name + "'"}}
               .dump()
        << "\n";
    perception::RenderOptions ro;
    ro.noise_sigma = noise;
    for (int f = 0; f < frames; ++f) {
      const double u = frames == 1 ? 0.0 : static_cast<double>(f) / (frames - 1);
      Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
      X_WO.linear() = R_WT * X_TO.linear();
      X_WO.translation() = *from + u * (*to - *from);
      const Eigen::Isometry3d X_WT = X_WO * X_TO.inverse();
      ro.seed = seed + static_cast<unsigned long long>(f);
      const cv::Mat image = perception::renderTags(*camera, {{tag, config.tagSize(tag), X_WC.inverse() * X_WT}}, ro,
                                                   config.detector.family);
      char name[64];
      std::snprintf(name, sizeof name, "frames/frame_%05d.png", f);
      if (!cv::imwrite((fs::path(out_dir) / name).string(), image)) throw std::runtime_error(std::string("cannot write ") + name);
      const double t = f / fps;
      rec << json{{"t", t}, {"image", {{"camera", camera->name}, {"file", name}}}}.dump() << "\n";
      truth << json{{"t", t}, {"tag", tag}, {"object", object ? json(object->name) : json(nullptr)},
                    {"position", scenario::toJson(Eigen::Vector3d(X_WO.translation()))},
                    {"tag_position", scenario::toJson(Eigen::Vector3d(X_WT.translation()))}}
                   .dump()
            << "\n";
    }
    std::printf("capstack-tag-sequence: %d frames of tag %d (camera '%s') in %s\n", frames, tag, camera->name.c_str(), out_dir.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "capstack-tag-sequence: %s\n", e.what());
    return 1;
  }
}
