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
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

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
    "  --seed N            noise seed (default 1)\n"
    "  --joints J=V,...    robot joint positions [rad] over home, for a camera on a link and the\n"
    "                      default path (e.g. head_1_joint=0.4,head_2_joint=0.2)\n"
    "  --in-camera         --from/--to are in the camera's optical frame (x right, y down, z ahead)\n"
    "  --video FILE        also write the frames as a Motion-JPEG .avi at --fps (for --camera)\n"
    "  --format png|jpg    format of the frame files (default png; jpg at quality 95)\n";

Eigen::Vector3d parseVec(const std::string& s, const char* flag) {
  Eigen::Vector3d v;
  char c1 = 0, c2 = 0;
  std::istringstream in(s);
  if (!(in >> v.x() >> c1 >> v.y() >> c2 >> v.z()) || c1 != ',' || c2 != ',')
    throw std::invalid_argument(std::string(flag) + ": expected X,Y,Z");
  return v;
}

// "name=value,name=value" → pairs.
std::vector<std::pair<std::string, double>> parseJoints(const std::string& s) {
  std::vector<std::pair<std::string, double>> out;
  std::istringstream in(s);
  std::string item;
  while (std::getline(in, item, ',')) {
    const auto eq = item.find('=');
    if (eq == std::string::npos || eq == 0) throw std::invalid_argument("--joints: expected NAME=VALUE,...");
    out.emplace_back(item.substr(0, eq), std::stod(item.substr(eq + 1)));
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, camera_name, out_dir, video_path, format = "png", link = "arm_right_tool_link";
  std::vector<std::pair<std::string, double>> joints;
  bool in_camera = false;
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
      if (a == "--in-camera") {
        in_camera = true;
        continue;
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
      else if (a == "--joints") joints = parseJoints(v);
      else if (a == "--video") video_path = v;
      else if (a == "--format") format = v;
      else throw std::invalid_argument("unknown option " + a);
    }
    if (format != "png" && format != "jpg") throw std::invalid_argument("--format: png or jpg");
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
    Eigen::VectorXd q = s.home;
    for (const auto& [name, value] : joints) {
      const int i = s.model.qIndex(name);
      if (i < 0) throw std::invalid_argument("--joints: unknown joint '" + name + "'");
      q[i] = value;
    }
    kinematics::KinematicsData kin(s.model);
    kinematics::forwardKinematics(s.model, kin, q);
    const int li = s.model.linkIndex(link);
    if (li < 0 && (!from || !to)) throw std::invalid_argument("unknown link '" + link + "'");
    const Eigen::Isometry3d X_WC = perception::cameraPose(*camera, &kin);
    if (in_camera) {
      if (!from || !to) throw std::invalid_argument("--in-camera needs --from and --to");
      from = X_WC * *from;
      to = X_WC * *to;
    }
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
    cv::VideoWriter video;
    if (!video_path.empty() &&
        !video.open(video_path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                    cv::Size(camera->width, camera->height), true))
      throw std::runtime_error("cannot write the video '" + video_path + "'");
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
      std::snprintf(name, sizeof name, "frames/frame_%05d.%s", f, format.c_str());
      if (!cv::imwrite((fs::path(out_dir) / name).string(), image, {cv::IMWRITE_JPEG_QUALITY, 95})) throw std::runtime_error(std::string("cannot write ") + name);
      if (video.isOpened()) {
        cv::Mat bgr = image;
        if (image.channels() == 1) cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
        video.write(bgr);
      }
      const double t = f / fps;
      rec << json{{"t", t}, {"image", {{"camera", camera->name}, {"file", name}}}}.dump() << "\n";
      truth << json{{"t", t}, {"tag", tag}, {"object", object ? json(object->name) : json(nullptr)},
                    {"position", scenario::toJson(Eigen::Vector3d(X_WO.translation()))},
                    {"tag_position", scenario::toJson(Eigen::Vector3d(X_WT.translation()))},
                    {"camera_position", scenario::toJson(Eigen::Vector3d(X_WC.translation()))}}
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
