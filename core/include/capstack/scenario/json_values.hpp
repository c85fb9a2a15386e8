#pragma once
// Reading validated values out of JSON configuration and messages. Every function throws
// std::invalid_argument with `where` in the message when the value is missing, of the wrong type
// or not finite. Quaternions are {x, y, z, w} (arrays [x, y, z, w] or objects).

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <string>

namespace capstack::scenario {

double number(const nlohmann::json& j, const std::string& where);
double numberOr(const nlohmann::json& obj, const char* key, double fallback, const std::string& where);
Eigen::Vector3d vec3(const nlohmann::json& j, const std::string& where);  // [x, y, z] or {x, y, z}
Eigen::Quaterniond quat(const nlohmann::json& j, const std::string& where);  // normalised; rejects ~0
std::string string(const nlohmann::json& obj, const char* key, const std::string& where);
bool boolOr(const nlohmann::json& obj, const char* key, bool fallback, const std::string& where);

nlohmann::json toJson(const Eigen::Vector3d& v);
nlohmann::json toJson(const Eigen::Quaterniond& q);  // [x, y, z, w]

}  // namespace capstack::scenario
