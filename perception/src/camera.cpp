#include "capstack/perception/camera.hpp"

#include "capstack/scenario/json_values.hpp"

#include <cmath>
#include <stdexcept>

namespace capstack::perception {

using nlohmann::json;

Eigen::Quaterniond lookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d z = target - eye;
  if (z.norm() < 1e-9) throw std::invalid_argument("look_at: the target is at the camera position");
  const Eigen::Vector3d zc = z.normalized();
  Eigen::Vector3d x = zc.cross(up);  // image x (right) = forward × up
  if (x.norm() < 1e-6) throw std::invalid_argument("look_at: the view direction is parallel to 'up'");
  x.normalize();
  const Eigen::Vector3d y = zc.cross(x);  // image y points down
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = zc;
  return Eigen::Quaterniond(R);
}

CameraConfig parseCamera(const json& j, const model::RobotModel* model, const std::string& where_in) {
  if (!j.is_object()) throw std::invalid_argument(where_in + ": expected an object");
  CameraConfig c;
  c.name = scenario::string(j, "name", where_in);
  const std::string where = where_in + "." + c.name;
  c.width = static_cast<int>(scenario::numberOr(j, "width", c.width, where));
  c.height = static_cast<int>(scenario::numberOr(j, "height", c.height, where));
  if (c.width <= 0 || c.height <= 0 || c.width > 16384 || c.height > 16384)
    throw std::invalid_argument(where + ": width and height must be 1..16384");
  if (j.contains("min_tag_pixels")) {
    c.min_tag_pixels = scenario::number(j["min_tag_pixels"], where + ".min_tag_pixels");
    if (!(*c.min_tag_pixels >= 4.0 && *c.min_tag_pixels <= 16384.0)) throw std::invalid_argument(where + ".min_tag_pixels: must be 4..16384");
  }
  const json& k = j.value("intrinsics", json());
  if (!k.is_object()) throw std::invalid_argument(where + ".intrinsics: expected {fx, fy, cx, cy}");
  c.K.fx = scenario::number(k.value("fx", json()), where + ".intrinsics.fx");
  c.K.fy = scenario::number(k.value("fy", json()), where + ".intrinsics.fy");
  c.K.cx = scenario::number(k.value("cx", json()), where + ".intrinsics.cx");
  c.K.cy = scenario::number(k.value("cy", json()), where + ".intrinsics.cy");
  if (c.K.fx <= 0.0 || c.K.fy <= 0.0) throw std::invalid_argument(where + ".intrinsics: fx and fy must be > 0");
  if (j.contains("distortion")) {
    const json& d = j["distortion"];
    if (!d.is_array() || !(d.size() == 0 || d.size() == 4 || d.size() == 5 || d.size() == 8))
      throw std::invalid_argument(where + ".distortion: expected 4, 5 or 8 coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6]])");
    for (std::size_t i = 0; i < d.size(); ++i) c.distortion.push_back(scenario::number(d[i], where + ".distortion"));
  }
  if (j.contains("link")) {
    c.link = scenario::string(j, "link", where);
    if (!model) throw std::invalid_argument(where + ".link: no robot model to resolve it");
    c.link_index = model->linkIndex(c.link);
    if (c.link_index < 0) throw std::invalid_argument(where + ".link: unknown link '" + c.link + "'");
  }
  const json& pose = j.value("pose", json::object());
  if (!pose.is_object()) throw std::invalid_argument(where + ".pose: expected {position, orientation | look_at}");
  c.X_PC = Eigen::Isometry3d::Identity();
  if (pose.contains("position")) c.X_PC.translation() = scenario::vec3(pose["position"], where + ".pose.position");
  if (pose.contains("orientation") && pose.contains("look_at"))
    throw std::invalid_argument(where + ".pose: give either orientation or look_at");
  if (pose.contains("orientation")) {
    c.X_PC.linear() = scenario::quat(pose["orientation"], where + ".pose.orientation").toRotationMatrix();
  } else if (pose.contains("look_at")) {
    const Eigen::Vector3d up = pose.contains("up") ? scenario::vec3(pose["up"], where + ".pose.up") : Eigen::Vector3d::UnitZ();
    try {
      c.X_PC.linear() = lookAt(c.X_PC.translation(), scenario::vec3(pose["look_at"], where + ".pose.look_at"), up).toRotationMatrix();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(where + ".pose." + e.what());
    }
  }
  return c;
}

Eigen::Isometry3d cameraPose(const CameraConfig& camera, const kinematics::KinematicsData* kin) {
  if (camera.link_index < 0 || !kin) return camera.X_PC;
  return kin->X_WL[static_cast<std::size_t>(camera.link_index)] * camera.X_PC;
}

}  // namespace capstack::perception
