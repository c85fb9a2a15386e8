// Forward kinematics and point Jacobians against central finite differences and orocos-kdl.
#include "capstack/kinematics/kinematics.hpp"
#include "kdl_reference.hpp"
#include "test_paths.hpp"

#include <gtest/gtest.h>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <random>

using namespace capstack;
using kinematics::KinematicsData;
using kinematics::Matrix6X;

namespace {

Eigen::VectorXd randomQ(const model::RobotModel& m, std::mt19937& rng) {
  Eigen::VectorXd q(m.nq);
  for (int i = 0; i < m.nq; ++i) {
    const double lo = std::isfinite(m.q_lower[i]) ? m.q_lower[i] : -3.0;
    const double hi = std::isfinite(m.q_upper[i]) ? m.q_upper[i] : 3.0;
    q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  return q;
}

// Central differences of the position of a point fixed on `link` and of the link's rotation.
Matrix6X numericJacobian(const model::RobotModel& m, int link, const Eigen::Vector3d& p_L, const Eigen::VectorXd& q) {
  const double h = 1e-6;
  Matrix6X J(6, m.nq);
  KinematicsData dp(m), dm(m);
  for (int i = 0; i < m.nq; ++i) {
    Eigen::VectorXd qp = q, qm = q;
    qp[i] += h;
    qm[i] -= h;
    kinematics::forwardKinematics(m, dp, qp);
    kinematics::forwardKinematics(m, dm, qm);
    const auto& Xp = dp.X_WL[static_cast<std::size_t>(link)];
    const auto& Xm = dm.X_WL[static_cast<std::size_t>(link)];
    J.col(i).head<3>() = (Xp * p_L - Xm * p_L) / (2 * h);
    const Eigen::AngleAxisd dR(Xp.linear() * Xm.linear().transpose());
    J.col(i).tail<3>() = dR.axis() * dR.angle() / (2 * h);
  }
  return J;
}

void checkAgainstFiniteDifferences(const model::RobotModel& m, int trials) {
  std::mt19937 rng(7);
  KinematicsData data(m);
  Matrix6X J(6, m.nq), Jref(6, m.nq);
  Eigen::Matrix<double, 3, Eigen::Dynamic> Jv(3, m.nq);
  for (int t = 0; t < trials; ++t) {
    const Eigen::VectorXd q = randomQ(m, rng);
    kinematics::forwardKinematics(m, data, q);
    for (std::size_t link = 1; link < m.links.size(); ++link) {
      const Eigen::Vector3d p_L = Eigen::Vector3d::Random() * 0.3;
      const Eigen::Vector3d p_W = data.X_WL[link] * p_L;
      kinematics::pointJacobian(m, data, static_cast<int>(link), p_W, J);
      Jref = numericJacobian(m, static_cast<int>(link), p_L, q);
      EXPECT_LT((J - Jref).cwiseAbs().maxCoeff(), 1e-7) << m.links[link].name;
      kinematics::pointJacobianLinear(m, data, static_cast<int>(link), p_W, Jv);
      EXPECT_LT((Jv - J.topRows<3>()).cwiseAbs().maxCoeff(), 1e-12);
    }
  }
}

void checkAgainstKdl(const std::string& urdf, const std::string& tip, int trials) {
  const model::RobotModel m = model::loadUrdfFile(urdf);
  const KDL::Chain chain = test::kdlChain(urdf, m.links[0].name, tip);
  KDL::ChainFkSolverPos_recursive fk(chain);
  KDL::ChainJntToJacSolver jac(chain);
  const int link = m.requireLink(tip);
  // KDL's chain coordinates are the movable joints from root to tip, in order.
  std::vector<int> q_of_chain;
  for (const int ji : m.support[static_cast<std::size_t>(link)]) q_of_chain.push_back(m.joints[static_cast<std::size_t>(ji)].q_index);
  ASSERT_EQ(q_of_chain.size(), chain.getNrOfJoints());

  std::mt19937 rng(11);
  KinematicsData data(m);
  Matrix6X J(6, m.nq);
  for (int t = 0; t < trials; ++t) {
    const Eigen::VectorXd q = randomQ(m, rng);
    kinematics::forwardKinematics(m, data, q);
    kinematics::linkJacobian(m, data, link, J);
    KDL::JntArray kq(chain.getNrOfJoints());
    for (unsigned i = 0; i < chain.getNrOfJoints(); ++i) kq(i) = q[q_of_chain[i]];
    KDL::Frame F;
    ASSERT_GE(fk.JntToCart(kq, F), 0);
    KDL::Jacobian KJ(chain.getNrOfJoints());
    ASSERT_GE(jac.JntToJac(kq, KJ), 0);
    const Eigen::Isometry3d& X = data.X_WL[static_cast<std::size_t>(link)];
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(X.translation()[r], F.p(r), 1e-12);
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(X.linear()(r, c), F.M(r, c), 1e-12);
    }
    for (unsigned i = 0; i < chain.getNrOfJoints(); ++i)
      for (int r = 0; r < 6; ++r) EXPECT_NEAR(J(r, q_of_chain[i]), KJ(r, i), 1e-12) << tip << " joint " << i << " row " << r;
  }
}

}  // namespace

TEST(Kinematics, DemoRobotMatchesFiniteDifferences) {
  checkAgainstFiniteDifferences(model::loadUrdfFile(test::demoUrdf()), 20);
}

TEST(Kinematics, DemoRobotMatchesKdl) {
  checkAgainstKdl(test::demoUrdf(), "arm_right_tool_link", 200);
  checkAgainstKdl(test::demoUrdf(), "arm_left_tool_link", 200);
  checkAgainstKdl(test::demoUrdf(), "head_camera_link", 100);
}

TEST(Kinematics, PandaMatchesKdlAndFiniteDifferences) {
  CAPSTACK_REQUIRE_SHARED(path, "models/panda_collision.urdf");
  checkAgainstKdl(path, "panda_link8", 200);
  checkAgainstKdl(path, "panda_hand_tcp", 200);
  checkAgainstFiniteDifferences(model::loadUrdfFile(path), 20);
}

TEST(Kinematics, TwistTransformShiftsTheOriginJacobian) {
  const auto m = model::loadUrdfFile(test::demoUrdf());
  KinematicsData data(m);
  std::mt19937 rng(3);
  kinematics::forwardKinematics(m, data, randomQ(m, rng));
  const int link = m.requireLink("arm_left_5_link");
  Matrix6X Jo(6, m.nq), Jp(6, m.nq);
  kinematics::linkJacobian(m, data, link, Jo);
  const Eigen::Vector3d r(0.1, -0.2, 0.05);
  Jp = Jo;
  kinematics::shiftJacobian(r, Jp);
  Eigen::Matrix<double, 6, 6> T = Eigen::Matrix<double, 6, 6>::Identity();
  T.topRightCorner<3, 3>() << 0, r.z(), -r.y(), -r.z(), 0, r.x(), r.y(), -r.x(), 0;  // −S(r)
  EXPECT_LT((Jp - T * Jo).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(Kinematics, MimicAndPrismaticJoints) {
  const auto m = model::loadUrdfString(
      "<robot name=\"t\"><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/><link name=\"d\"/>"
      "<joint name=\"r\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><origin xyz=\"0 0 0.3\" rpy=\"0.2 0.1 0\"/>"
      "<axis xyz=\"0 1 1\"/><limit lower=\"-2\" upper=\"2\" velocity=\"1\" effort=\"1\"/></joint>"
      "<joint name=\"p\" type=\"prismatic\"><parent link=\"b\"/><child link=\"c\"/><origin xyz=\"0.2 0 0\"/>"
      "<axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"0.4\" velocity=\"1\" effort=\"1\"/></joint>"
      "<joint name=\"m\" type=\"revolute\"><parent link=\"c\"/><child link=\"d\"/><origin xyz=\"0.1 0 0\"/>"
      "<axis xyz=\"0 0 1\"/><limit lower=\"-2\" upper=\"2\" velocity=\"1\" effort=\"1\"/><mimic joint=\"r\" multiplier=\"-0.5\" offset=\"0.3\"/></joint>"
      "</robot>");
  ASSERT_EQ(m.nq, 2);
  checkAgainstFiniteDifferences(m, 30);
  KinematicsData data(m);
  Eigen::VectorXd q(2);
  q << 0.4, 0.1;
  kinematics::forwardKinematics(m, data, q);
  const Eigen::Matrix3d R_cd = data.X_WL[2].linear().transpose() * data.X_WL[3].linear();
  EXPECT_NEAR(Eigen::AngleAxisd(R_cd).angle(), std::abs(-0.5 * 0.4 + 0.3), 1e-12);
}
