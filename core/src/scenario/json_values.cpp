#include "capstack/scenario/json_values.hpp"

#include <cmath>
#include <stdexcept>

namespace capstack::scenario {

double number(const nlohmann::json& j, const std::string& where) {
  if (!j.is_number()) throw std::invalid_argument(where + ": expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) throw std::invalid_argument(where + ": not finite");
  return v;
}

double numberOr(const nlohmann::json& obj, const char* key, double fallback, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  return number(obj[key], where + "." + key);
}

Eigen::Vector3d vec3(const nlohmann::json& j, const std::string& where) {
  Eigen::Vector3d v;
  if (j.is_array() && j.size() == 3) {
    for (std::size_t i = 0; i < 3; ++i) v[static_cast<Eigen::Index>(i)] = number(j[i], where + "[" + std::to_string(i) + "]");
  } else if (j.is_object() && j.contains("x") && j.contains("y") && j.contains("z")) {
    v = {number(j["x"], where + ".x"), number(j["y"], where + ".y"), number(j["z"], where + ".z")};
  } else {
    throw std::invalid_argument(where + ": expected [x, y, z]");
  }
  return v;
}

Eigen::Quaterniond quat(const nlohmann::json& j, const std::string& where) {
  Eigen::Quaterniond q;
  if (j.is_array() && j.size() == 4) {
    q = Eigen::Quaterniond(number(j[3], where + "[3]"), number(j[0], where + "[0]"), number(j[1], where + "[1]"),
                           number(j[2], where + "[2]"));
  } else if (j.is_object() && j.contains("x") && j.contains("y") && j.contains("z") && j.contains("w")) {
    q = Eigen::Quaterniond(number(j["w"], where + ".w"), number(j["x"], where + ".x"), number(j["y"], where + ".y"),
                           number(j["z"], where + ".z"));
  } else {
    throw std::invalid_argument(where + ": expected a quaternion [x, y, z, w]");
  }
  if (q.norm() < 1e-6) throw std::invalid_argument(where + ": quaternion of zero length");
  return q.normalized();
}

std::string string(const nlohmann::json& obj, const char* key, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key) || !obj[key].is_string())
    throw std::invalid_argument(where + ": needs a string \"" + key + "\"");
  return obj[key].get<std::string>();
}

bool boolOr(const nlohmann::json& obj, const char* key, bool fallback, const std::string& where) {
  if (!obj.is_object() || !obj.contains(key)) return fallback;
  if (!obj[key].is_boolean()) throw std::invalid_argument(where + "." + key + ": expected true or false");
  return obj[key].get<bool>();
}

nlohmann::json toJson(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }
nlohmann::json toJson(const Eigen::Quaterniond& q) { return nlohmann::json::array({q.x(), q.y(), q.z(), q.w()}); }

}  // namespace capstack::scenario
