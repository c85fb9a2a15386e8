// Forward kinematics plus the Jacobians of both wrists of the demo robot, side by side with KDL's
// ChainFkSolverPos_recursive + ChainJntToJacSolver on the same chains (one FK + one Jacobian
// solver call per chain, as a KDL user would do it). Goal: at least 3× faster than KDL.
#include "capstack/kinematics/kinematics.hpp"
#include "kdl_reference.hpp"
#include "support/ratio_report.hpp"

#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>

#include <random>

using namespace capstack;

namespace {

const std::string kUrdf = std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/reemh.urdf";

std::vector<Eigen::VectorXd> randomConfigurations(const model::RobotModel& m, int n) {
  std::mt19937 rng(1);
  std::vector<Eigen::VectorXd> qs;
  for (int k = 0; k < n; ++k) {
    Eigen::VectorXd q(m.nq);
    for (int i = 0; i < m.nq; ++i) q[i] = std::uniform_real_distribution<double>(m.q_lower[i], m.q_upper[i])(rng);
    qs.push_back(q);
  }
  return qs;
}

void BM_Capstack_FkAndBothWristJacobians(benchmark::State& state) {
  const model::RobotModel m = model::loadUrdfFile(kUrdf);
  kinematics::KinematicsData kin(m);
  kinematics::Matrix6X Jl(6, m.nq), Jr(6, m.nq);
  const int left = m.requireLink("arm_left_tool_link"), right = m.requireLink("arm_right_tool_link");
  const auto qs = randomConfigurations(m, 64);
  std::size_t i = 0;
  for (auto _ : state) {
    kinematics::forwardKinematics(m, kin, qs[i++ & 63]);
    kinematics::linkJacobian(m, kin, left, Jl);
    kinematics::linkJacobian(m, kin, right, Jr);
    benchmark::DoNotOptimize(Jl.data());
    benchmark::DoNotOptimize(Jr.data());
  }
}
BENCHMARK(BM_Capstack_FkAndBothWristJacobians);

void BM_Kdl_FkAndBothWristJacobians(benchmark::State& state) {
  const model::RobotModel m = model::loadUrdfFile(kUrdf);
  const KDL::Chain cl = test::kdlChain(kUrdf, "base_link", "arm_left_tool_link");
  const KDL::Chain cr = test::kdlChain(kUrdf, "base_link", "arm_right_tool_link");
  KDL::ChainFkSolverPos_recursive fkl(cl), fkr(cr);
  KDL::ChainJntToJacSolver jl(cl), jr(cr);
  KDL::JntArray ql(cl.getNrOfJoints()), qr(cr.getNrOfJoints());
  KDL::Jacobian Jl(cl.getNrOfJoints()), Jr(cr.getNrOfJoints());
  KDL::Frame Fl, Fr;
  auto chainIndices = [&](const std::string& tip) {
    std::vector<int> idx;
    for (const int j : m.support[static_cast<std::size_t>(m.requireLink(tip))]) idx.push_back(m.joints[static_cast<std::size_t>(j)].q_index);
    return idx;
  };
  const std::vector<int> il = chainIndices("arm_left_tool_link"), ir = chainIndices("arm_right_tool_link");
  const auto qs = randomConfigurations(m, 64);
  std::size_t i = 0;
  for (auto _ : state) {
    const Eigen::VectorXd& q = qs[i++ & 63];
    for (std::size_t k = 0; k < il.size(); ++k) ql(static_cast<unsigned>(k)) = q[il[k]];
    for (std::size_t k = 0; k < ir.size(); ++k) qr(static_cast<unsigned>(k)) = q[ir[k]];
    fkl.JntToCart(ql, Fl);
    fkr.JntToCart(qr, Fr);
    jl.JntToJac(ql, Jl);
    jr.JntToJac(qr, Jr);
    benchmark::DoNotOptimize(Jl.data.data());
    benchmark::DoNotOptimize(Jr.data.data());
  }
}
BENCHMARK(BM_Kdl_FkAndBothWristJacobians);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_Capstack_FkAndBothWristJacobians", "BM_Kdl_FkAndBothWristJacobians"}});
}
