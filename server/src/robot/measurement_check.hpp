#pragma once
// Checks each measurement of a measuring backend before the controller works from it
// (docs/configuration.md, "Robot backends"): finite, inside the joint limits (with a tolerance)
// and within the tracking bound of the previous tick's command. Allocation-free.

#include "capstack/model/robot_model.hpp"

#include <Eigen/Core>

namespace capstack::server {

struct MeasurementLimits {
  double tracking = 0.05;          // largest |q_measured − q_commanded| one period after the command [rad or m]
  double limit_tolerance = 0.02;   // how far outside its joint limits a measured joint may be [rad or m]
};

class MeasurementCheck {
 public:
  MeasurementCheck(const model::RobotModel& model, MeasurementLimits limits) : model_(model), limits_(limits) {}

  // nullptr when the measurement is good, else the cause: "measurement_not_finite",
  // "measurement_out_of_limits" or "tracking_error"; joint() and value() then say where.
  // q_commanded: the previous tick's command (nullptr: no tracking check, e.g. the first tick).
  const char* check(const Eigen::VectorXd& q_measured, const Eigen::VectorXd* q_commanded);
  int joint() const { return joint_; }
  double value() const { return value_; }
  // The largest |q_measured − q_commanded| of the last check (0 without a command).
  double trackingError() const { return tracking_error_; }
  const MeasurementLimits& limits() const { return limits_; }

 private:
  const model::RobotModel& model_;
  MeasurementLimits limits_;
  int joint_ = -1;
  double value_ = 0.0, tracking_error_ = 0.0;
};

}  // namespace capstack::server
