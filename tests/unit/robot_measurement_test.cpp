// The check of a measuring backend's measurements (server/src/robot/measurement_check.hpp).
#include "robot/measurement_check.hpp"

#include "capstack/model/robot_model.hpp"
#include "test_paths.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

using namespace capstack;
using namespace capstack::server;

namespace {

const char* cause(MeasurementCheck& check, const Eigen::VectorXd& q, const Eigen::VectorXd* command) {
  const char* c = check.check(q, command);
  return c != nullptr ? c : "good";
}

}  // namespace

TEST(MeasurementCheck, NamesTheCauseAndTheJoint) {
  const model::RobotModel m = model::loadUrdfFile(test::demoUrdf());
  MeasurementCheck check(m, {0.05, 0.02});
  const Eigen::VectorXd q = m.neutralConfiguration();
  EXPECT_STREQ(cause(check, q, nullptr), "good");
  EXPECT_STREQ(cause(check, q, &q), "good");
  EXPECT_EQ(check.trackingError(), 0.0);

  const int j = m.qIndex("arm_left_4_joint");
  Eigen::VectorXd bad = q;
  bad[j] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_STREQ(cause(check, bad, &q), "measurement_not_finite");
  EXPECT_EQ(check.joint(), j);
  bad[j] = std::numeric_limits<double>::infinity();
  EXPECT_STREQ(cause(check, bad, &q), "measurement_not_finite");

  bad = q;
  bad[j] = m.q_upper[j] + 0.019;  // within the tolerance
  EXPECT_STREQ(cause(check, bad, nullptr), "good");
  bad[j] = m.q_upper[j] + 0.021;
  EXPECT_STREQ(cause(check, bad, nullptr), "measurement_out_of_limits");
  EXPECT_EQ(check.joint(), j);
  EXPECT_DOUBLE_EQ(check.value(), m.q_upper[j] + 0.021);

  Eigen::VectorXd command = q;
  command[j] += 0.049;
  EXPECT_STREQ(cause(check, q, &command), "good");
  EXPECT_NEAR(check.trackingError(), 0.049, 1e-15);
  command[j] = q[j] - 0.051;
  EXPECT_STREQ(cause(check, q, &command), "tracking_error");
  EXPECT_EQ(check.joint(), j);
  EXPECT_NEAR(check.value(), 0.051, 1e-15);
}
