#include "capstack/tasks/task.hpp"

#include <cmath>

namespace capstack::tasks {

bool Task::setGain(double k) {
  if (!std::isfinite(k) || k < 0.0) return false;
  gain_ = k;
  return true;
}

bool Task::setDamping(double mu) {
  if (!std::isfinite(mu) || mu < 0.0) return false;
  damping_ = mu;
  return true;
}

bool Task::setSpeedLimits(double linear, double angular) {
  if (!(linear > 0.0) || !(angular > 0.0)) return false;
  max_speed_ = linear;
  max_angular_speed_ = angular;
  return true;
}

}  // namespace capstack::tasks
