// The demo robot's whole collision matrix (29 capsule pairs, culling off so every pair is
// computed exactly) evaluated by CollisionMatrix::evaluateAll (the batched SIMD path) and pair by
// pair through evaluate() (the lazy path of the tasks), per pair, side by side with
// fcl::distance on the same capsule pairs (fcl::Capsule objects placed once per configuration,
// one DistanceRequest reused, the result cleared before each query). And the broad phase on the
// generated 32-joint humanoid (tests/data/humanoid32, 867 self pairs, d_i = 0.12 m): update() and
// the candidates() sweep per pair, beside computing every pair exactly (evaluateAll, culling off).
#include "capstack/collision/collision_matrix.hpp"
#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/srdf.hpp"
#include "support/ratio_report.hpp"

#include <fcl/narrowphase/distance.h>

#include <memory>
#include <random>

using namespace capstack;

namespace {

const std::string kModels = std::string(CAPSTACK_SOURCE_DIR) + "/models/reemh/";

struct Fixture {
  model::RobotModel model = model::loadUrdfFile(kModels + "reemh.urdf");
  collision::CollisionMatrix matrix{model, {collision::loadCapsuleFile(kModels + "capsules.json", model),
                                            collision::loadSrdfDisabledPairs(kModels + "reemh.srdf"),
                                            {0.03, 1e3, 1.0, true}, {}, 0}};
  std::vector<kinematics::KinematicsData> kins;
  Fixture() {
    std::mt19937 rng(3);
    for (int k = 0; k < 32; ++k) {
      Eigen::VectorXd q(model.nq);
      for (int i = 0; i < model.nq; ++i) q[i] = std::uniform_real_distribution<double>(model.q_lower[i], model.q_upper[i])(rng);
      kins.emplace_back(model);
      kinematics::forwardKinematics(model, kins.back(), q);
    }
  }
};

void BM_Capstack_CollisionMatrix(benchmark::State& state) {
  Fixture f;
  std::size_t i = 0;
  for (auto _ : state) {
    f.matrix.update(f.kins[i++ & 31]);
    f.matrix.evaluateAll();
    benchmark::DoNotOptimize(f.matrix.result(0).distance);
  }
  state.counters["pairs"] = f.matrix.selfPairCount();
  state.counters["ns_per_pair"] = benchmark::Counter(static_cast<double>(state.iterations()) * f.matrix.selfPairCount(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Capstack_CollisionMatrix);

// The lazy path the tasks use: evaluate() pair by pair (scalar kernel, per-request bookkeeping).
void BM_Capstack_PairByPair(benchmark::State& state) {
  Fixture f;
  std::size_t i = 0;
  for (auto _ : state) {
    f.matrix.update(f.kins[i++ & 31]);
    for (int k = 0; k < f.matrix.selfPairCount(); ++k) benchmark::DoNotOptimize(f.matrix.evaluate(k).distance);
  }
  state.counters["ns_per_pair"] = benchmark::Counter(static_cast<double>(state.iterations()) * f.matrix.selfPairCount(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Capstack_PairByPair);

void BM_Fcl_CollisionMatrix(benchmark::State& state) {
  Fixture f;
  const auto& caps = f.matrix.capsules();
  std::vector<std::unique_ptr<fcl::CollisionObjectd>> objects;
  std::vector<Eigen::Isometry3d> X_LC(caps.size());
  for (std::size_t c = 0; c < caps.size(); ++c) {
    const Eigen::Vector3d axis = caps[c].b_L - caps[c].a_L;
    X_LC[c].setIdentity();
    X_LC[c].translation() = 0.5 * (caps[c].a_L + caps[c].b_L);
    X_LC[c].linear() = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), axis).toRotationMatrix();
    objects.push_back(std::make_unique<fcl::CollisionObjectd>(std::make_shared<fcl::Capsuled>(caps[c].radius, axis.norm())));
  }
  fcl::DistanceRequestd request;
  request.enable_nearest_points = true;
  fcl::DistanceResultd result;
  std::size_t i = 0;
  for (auto _ : state) {
    const auto& kin = f.kins[i++ & 31];
    for (std::size_t c = 0; c < caps.size(); ++c) {
      objects[c]->setTransform(kin.X_WL[static_cast<std::size_t>(caps[c].link)] * X_LC[c]);
      objects[c]->computeAABB();
    }
    for (int k = 0; k < f.matrix.selfPairCount(); ++k) {
      const auto& p = f.matrix.pairs()[static_cast<std::size_t>(k)];
      result.clear();
      fcl::distance(objects[static_cast<std::size_t>(p.a)].get(), objects[static_cast<std::size_t>(p.b)].get(), request, result);
      benchmark::DoNotOptimize(result.min_distance);
    }
  }
  state.counters["pairs"] = f.matrix.selfPairCount();
  state.counters["ns_per_pair"] = benchmark::Counter(static_cast<double>(state.iterations()) * f.matrix.selfPairCount(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Fcl_CollisionMatrix);

struct HumanoidFixture {
  const std::string dir = std::string(CAPSTACK_SOURCE_DIR) + "/tests/data/humanoid32/";
  model::RobotModel model = model::loadUrdfFile(dir + "humanoid32.urdf");
  std::vector<collision::LinkCapsule> capsules = collision::loadCapsuleFile(dir + "capsules.json", model);
  std::vector<collision::LinkPair> disabled = collision::loadSrdfDisabledPairs(dir + "humanoid32.srdf");
  std::vector<kinematics::KinematicsData> kins;
  HumanoidFixture() {
    std::mt19937 rng(4);
    for (int k = 0; k < 32; ++k) {
      Eigen::VectorXd q(model.nq);
      for (int i = 0; i < model.nq; ++i) q[i] = std::uniform_real_distribution<double>(model.q_lower[i], model.q_upper[i])(rng);
      kins.emplace_back(model);
      kinematics::forwardKinematics(model, kins.back(), q);
    }
  }
};

// The broad phase alone: update() and the sweep, per self pair.
void BM_Capstack_Humanoid32BroadPhase(benchmark::State& state) {
  HumanoidFixture f;
  collision::CollisionMatrix m(f.model, {f.capsules, f.disabled, {0.03, 0.12, 0.5, true}, {}, 0});
  std::size_t i = 0, kept = 0;
  for (auto _ : state) {
    m.update(f.kins[i++ & 31]);
    kept += m.candidates().size();
    benchmark::DoNotOptimize(m.candidates().data());
  }
  state.counters["pairs"] = m.selfPairCount();
  state.counters["candidates"] = static_cast<double>(kept) / static_cast<double>(state.iterations());
  state.counters["ns_per_pair"] = benchmark::Counter(static_cast<double>(state.iterations()) * m.selfPairCount(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Capstack_Humanoid32BroadPhase);

// Every pair computed exactly (batched, culling off), per self pair.
void BM_Capstack_Humanoid32AllPairs(benchmark::State& state) {
  HumanoidFixture f;
  collision::CollisionMatrix m(f.model, {f.capsules, f.disabled, {0.03, 0.12, 0.5, true}, {}, 0});
  m.setBroadPhase(false);
  std::size_t i = 0;
  for (auto _ : state) {
    m.update(f.kins[i++ & 31]);
    m.evaluateAll();
    benchmark::DoNotOptimize(m.result(0).distance);
  }
  state.counters["ns_per_pair"] = benchmark::Counter(static_cast<double>(state.iterations()) * m.selfPairCount(),
                                                      benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_Capstack_Humanoid32AllPairs);

}  // namespace

int main(int argc, char** argv) {
  return bench::runWithRatios(argc, argv, {{"BM_Capstack_CollisionMatrix", "BM_Fcl_CollisionMatrix"},
                                           {"BM_Capstack_PairByPair", "BM_Fcl_CollisionMatrix"},
                                           {"BM_Capstack_CollisionMatrix", "BM_Capstack_PairByPair"},
                                           {"BM_Capstack_Humanoid32BroadPhase", "BM_Capstack_Humanoid32AllPairs"}});
}
