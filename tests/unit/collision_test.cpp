// Capsule sources, SRDF and the lazy collision matrix on the demo robot and the Panda; the broad
// phase on the generated 32-joint humanoid.
#include "capstack/collision/collision_matrix.hpp"
#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/scenario/scenario.hpp"
#include "capstack/tasks/frame_task.hpp"
#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <set>

using namespace capstack;
using ::testing::HasSubstr;

namespace {

struct Demo {
  model::RobotModel model = model::loadUrdfFile(test::demoUrdf());
  std::vector<collision::LinkCapsule> capsules = collision::loadCapsuleFile(test::sourcePath("models/reemh/capsules.json"), model);
  std::vector<collision::LinkPair> disabled = collision::loadSrdfDisabledPairs(test::sourcePath("models/reemh/reemh.srdf"));
  collision::CollisionMatrix matrix() const { return collision::CollisionMatrix(model, {capsules, disabled, {}, {}, 4}); }
  Eigen::VectorXd home() const {
    Eigen::VectorXd q = model.neutralConfiguration();
    for (const char* side : {"left", "right"}) {
      q[model.qIndex(std::string("arm_") + side + "_1_joint")] = 0.3;
      q[model.qIndex(std::string("arm_") + side + "_2_joint")] = -0.25;
      q[model.qIndex(std::string("arm_") + side + "_4_joint")] = 1.2;
    }
    return q;
  }
};

std::string capsuleError(const std::string& json, const model::RobotModel& m) {
  try {
    collision::parseCapsules(json, m, "caps.json");
  } catch (const model::ModelError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(CollisionMatrix, DemoRobotPairsFollowAdjacencyAndSrdf) {
  const Demo d;
  ASSERT_EQ(d.capsules.size(), 9u);  // thesis Table 6.2
  const auto m = d.matrix();
  std::set<std::string> names;
  for (int k = 0; k < m.selfPairCount(); ++k) names.insert(m.pairs()[static_cast<std::size_t>(k)].name);
  // 2 same-arm (3–7) + 9 left×right + 2×3×3 arm×body; torso_1–torso_2 and torso_2–head_1 are adjacent,
  // torso_1–head_1 and 3–5, 5–7 of an arm are disabled by the SRDF.
  EXPECT_EQ(m.selfPairCount(), 29);
  EXPECT_TRUE(names.count("arm_left_3|arm_left_7"));
  EXPECT_TRUE(names.count("torso_2|arm_right_5"));
  EXPECT_TRUE(names.count("head_1|arm_left_7"));
  EXPECT_FALSE(names.count("torso_1|torso_2"));
  EXPECT_FALSE(names.count("torso_2|head_1"));
  EXPECT_FALSE(names.count("torso_1|head_1"));
  EXPECT_FALSE(names.count("arm_left_3|arm_left_5"));
  EXPECT_EQ(m.findPair("arm_right_7", "arm_left_7"), m.findPair("arm_left_7", "arm_right_7"));
  EXPECT_EQ(m.findPair("torso_1", "torso_2"), -1);
  EXPECT_EQ(m.pairCount(), 29 + 4 * 9);
}

TEST(CollisionMatrix, HomePoseIsCollisionFree) {
  const Demo d;
  auto m = d.matrix();
  kinematics::KinematicsData kin(d.model);
  kinematics::forwardKinematics(d.model, kin, d.home());
  m.update(kin);
  for (int k = 0; k < m.selfPairCount(); ++k) {
    const auto& r = m.evaluate(k);
    EXPECT_GT(r.distance, m.params(k).d_s) << m.pairs()[static_cast<std::size_t>(k)].name;
  }
}

TEST(CollisionMatrix, LazyEvaluationAtMostOncePerTickAndCulling) {
  const Demo d;
  auto m = d.matrix();
  kinematics::KinematicsData kin(d.model);
  kinematics::forwardKinematics(d.model, kin, d.home());
  m.update(kin);
  EXPECT_EQ(m.tickCounters().evaluated + m.tickCounters().culled, 0u) << "update() must not compute pairs";
  const int near = m.findPair("arm_left_3", "torso_2");  // upper arm beside the chest: inside d_i
  const int far = m.findPair("arm_left_7", "arm_right_7");  // hands half a metre apart: culled
  ASSERT_GE(near, 0);
  ASSERT_GE(far, 0);
  m.evaluate(near);
  m.evaluate(near);
  m.evaluate(far);
  EXPECT_EQ(m.tickCounters().requests, 3u);
  EXPECT_EQ(m.tickCounters().evaluated, 1u);
  EXPECT_EQ(m.tickCounters().culled, 1u);
  EXPECT_TRUE(m.result(far).culled);
  EXPECT_FALSE(m.result(near).culled);
  EXPECT_FALSE(m.result(m.findPair("head_1", "arm_right_3")).evaluated) << "never asked for";
  // The culled pair's lower bound really is a lower bound.
  collision::CollisionMatrix exact(d.model, {d.capsules, d.disabled, {0.03, 10.0, 1.0, true}, {}, 0});
  exact.update(kin);
  EXPECT_LE(m.result(far).distance, exact.evaluate(exact.findPair("arm_left_7", "arm_right_7")).distance);
  // The next tick computes again.
  m.update(kin);
  m.evaluate(near);
  EXPECT_EQ(m.tickCounters().evaluated, 1u);
  EXPECT_EQ(m.totalCounters().evaluated, 2u);
}

TEST(CollisionMatrix, ResultsMatchTheKernelAndAreConsistent) {
  const Demo d;
  collision::CollisionMatrix m(d.model, {d.capsules, d.disabled, {0.03, 100.0, 1.0, true}, {}, 0});  // no culling
  kinematics::KinematicsData kin(d.model);
  std::mt19937 rng(5);
  for (int trial = 0; trial < 50; ++trial) {
    Eigen::VectorXd q(d.model.nq);
    for (int i = 0; i < d.model.nq; ++i) q[i] = std::uniform_real_distribution<double>(d.model.q_lower[i], d.model.q_upper[i])(rng);
    kinematics::forwardKinematics(d.model, kin, q);
    m.update(kin);
    m.evaluateAll();
    for (int k = 0; k < m.selfPairCount(); ++k) {
      const auto& r = m.result(k);
      const auto& p = m.pairs()[static_cast<std::size_t>(k)];
      ASSERT_TRUE(r.evaluated);
      ASSERT_FALSE(r.culled);
      EXPECT_NEAR(r.nhat_BA_W.norm(), 1.0, 1e-12);
      EXPECT_LT((r.p_WA - r.p_WB - r.distance * r.nhat_BA_W).norm(), 1e-12);
      // Witness points lie on the capsule surfaces.
      auto surface = [&](int c, const Eigen::Vector3d& x) {
        const Eigen::Vector3d a = m.segmentStart(c), b = m.segmentEnd(c);
        const double t = std::clamp((x - a).dot(b - a) / std::max((b - a).squaredNorm(), 1e-30), 0.0, 1.0);
        return (x - (a + t * (b - a))).norm() - m.capsules()[static_cast<std::size_t>(c)].radius;
      };
      EXPECT_NEAR(surface(p.a, r.p_WA), 0.0, 1e-9);
      EXPECT_NEAR(surface(p.b, r.p_WB), 0.0, 1e-9);
    }
  }
}

// The batched evaluateAll() and pair-by-pair evaluate() give the same results and counters.
TEST(CollisionMatrix, EvaluateAllEqualsPairByPairEvaluation) {
  const Demo d;
  collision::CollisionMatrix batched(d.model, {d.capsules, d.disabled, {}, {}, 2});
  collision::CollisionMatrix single(d.model, {d.capsules, d.disabled, {}, {}, 2});
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
  for (auto* m : {&batched, &single}) m->setObject("ball", geometry::Sphere{0.08}, X);
  ASSERT_TRUE(batched.setParams(3, {0.03, 0.15, 1.0, false}));  // a disabled pair is skipped
  ASSERT_TRUE(single.setParams(3, {0.03, 0.15, 1.0, false}));
  kinematics::KinematicsData kin(d.model);
  std::mt19937 rng(9);
  for (int trial = 0; trial < 100; ++trial) {
    Eigen::VectorXd q(d.model.nq);
    for (int i = 0; i < d.model.nq; ++i) q[i] = std::uniform_real_distribution<double>(d.model.q_lower[i], d.model.q_upper[i])(rng);
    kinematics::forwardKinematics(d.model, kin, q);
    batched.update(kin);
    single.update(kin);
    batched.evaluateAll();
    for (int k = 0; k < single.pairCount(); ++k)
      if (single.isLive(k)) single.evaluate(k);
    EXPECT_EQ(batched.tickCounters().evaluated, single.tickCounters().evaluated);
    EXPECT_EQ(batched.tickCounters().culled, single.tickCounters().culled);
    EXPECT_EQ(batched.tickCounters().requests, single.tickCounters().requests);
    for (int k = 0; k < single.pairCount(); ++k) {
      const auto& a = batched.result(k);
      const auto& b = single.result(k);
      ASSERT_EQ(a.evaluated, b.evaluated) << k;
      if (!b.evaluated) continue;
      ASSERT_EQ(a.culled, b.culled) << k;
      EXPECT_NEAR(a.distance, b.distance, 1e-15) << k;
      if (b.culled) continue;
      EXPECT_LT((a.p_WA - b.p_WA).norm(), 1e-15) << k;
      EXPECT_LT((a.nhat_BA_W - b.nhat_BA_W).norm(), 1e-14) << k;
    }
  }
  EXPECT_GT(batched.totalCounters().evaluated, 500u);
  EXPECT_GT(batched.totalCounters().culled, 500u);
}

TEST(CollisionMatrix, ObjectsEnterAndLeaveWithoutNewPairs) {
  const Demo d;
  auto m = d.matrix();
  const int pairs = m.pairCount();
  kinematics::KinematicsData kin(d.model);
  kinematics::forwardKinematics(d.model, kin, d.home());
  const Eigen::Vector3d hand = kin.X_WL[static_cast<std::size_t>(d.model.requireLink("arm_right_tool_link"))].translation();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = hand + Eigen::Vector3d(0.25, 0.0, 0.0);
  const int slot = m.setObject("ball", geometry::Sphere{0.05}, X, Eigen::Vector3d(-0.3, 0, 0));
  ASSERT_GE(slot, 0);
  EXPECT_EQ(m.pairCount(), pairs);
  const int k = m.findPair("arm_right_7", "ball");
  ASSERT_GE(k, m.selfPairCount());
  EXPECT_TRUE(m.isLive(k));
  m.update(kin);
  const auto& r = m.evaluate(k);
  EXPECT_FALSE(r.culled);
  EXPECT_GT(r.distance, 0.1);
  EXPECT_LT(r.distance, 0.25);
  EXPECT_LT(r.nhat_BA_W.x(), -0.9) << "the normal points from the ball (B, at +x) towards the hand (A)";

  const int box = m.setObject("crate", geometry::Box{Eigen::Vector3d(0.2, 0.2, 0.2)}, X);
  ASSERT_GE(box, 0);
  m.update(kin);
  const auto& rb = m.evaluate(m.findPair("arm_right_7", "crate"));
  EXPECT_LT(rb.distance, r.distance) << "the box reaches further towards the hand than the ball";

  EXPECT_EQ(m.setObject("bad", geometry::Sphere{-1.0}, X), -1);
  EXPECT_TRUE(m.removeObject("ball"));
  EXPECT_FALSE(m.isLive(k));
  EXPECT_FALSE(m.removeObject("ball"));
  EXPECT_EQ(m.findPair("arm_right_7", "ball"), -1);
  for (int i = 0; i < 3; ++i) EXPECT_GE(m.setObject("o" + std::to_string(i), geometry::Sphere{0.1}, X), 0);
  EXPECT_EQ(m.setObject("one_too_many", geometry::Sphere{0.1}, X), -1) << "capacity 4: crate + o0..o2";
}

TEST(CollisionMatrix, ParametersAreValidated) {
  const Demo d;
  auto m = d.matrix();
  EXPECT_FALSE(m.setParams(0, {0.1, 0.05, 1.0, true}));   // d_i <= d_s
  EXPECT_FALSE(m.setParams(0, {0.01, 0.1, 0.0, true}));   // epsilon <= 0
  EXPECT_FALSE(m.setParams(0, {std::nan(""), 0.1, 1.0, true}));
  EXPECT_FALSE(m.setParams(-1, {}));
  EXPECT_TRUE(m.setParams(0, {0.05, 0.2, 2.0, false}));
  EXPECT_FALSE(m.isLive(0));
  EXPECT_DOUBLE_EQ(m.params(0).epsilon, 2.0);
  EXPECT_THROW(collision::CollisionMatrix(d.model, {d.capsules, {{"nope", "torso_1_link", ""}}, {}, {}, 0}), model::ModelError);
}

TEST(LinkCapsules, CapsuleFileErrorsNameTheEntry) {
  const Demo d;
  EXPECT_THAT(capsuleError("{", d.model), HasSubstr("caps.json: malformed JSON"));
  EXPECT_THAT(capsuleError("{\"capsules\": [{\"name\": \"c\", \"link\": \"nope\", \"a\": [0,0,0], \"b\": [0,0,1], \"radius\": 0.1}]}", d.model),
              HasSubstr("capsule 'c': unknown link 'nope'"));
  EXPECT_THAT(capsuleError("{\"capsules\": [{\"name\": \"c\", \"link\": \"torso_1_link\", \"a\": [0,0], \"b\": [0,0,1], \"radius\": 0.1}]}", d.model),
              HasSubstr("\"a\" must be an array [x, y, z]"));
  EXPECT_THAT(capsuleError("{\"capsules\": [{\"name\": \"c\", \"link\": \"torso_1_link\", \"a\": [0,0,0], \"b\": [0,0,1], \"radius\": 0}]}", d.model),
              HasSubstr("\"radius\" must be a number > 0"));
  EXPECT_THAT(capsuleError("{\"capsules\": [{\"name\": \"c\", \"link\": \"torso_1_link\", \"a\": [0,0,0], \"b\": [0,0,1], \"radius\": 1},"
                           "{\"name\": \"c\", \"link\": \"torso_1_link\", \"a\": [0,0,0], \"b\": [0,0,1], \"radius\": 1}]}", d.model),
              HasSubstr("capsule 'c' is defined twice"));
}

TEST(LinkCapsules, SrdfErrors) {
  EXPECT_THROW(collision::parseSrdfDisabledPairs("<robot><disable_collisions link1=\"a\"/></robot>", "x.srdf"), model::ModelError);
  EXPECT_THROW(collision::parseSrdfDisabledPairs("<robot", "x.srdf"), model::ModelError);
  const auto pairs = collision::parseSrdfDisabledPairs("<robot><disable_collisions link1=\"a\" link2=\"b\" reason=\"Never\"/></robot>");
  ASSERT_EQ(pairs.size(), 1u);
  EXPECT_EQ(pairs[0].reason, "Never");
}

TEST(LinkCapsules, CylinderWithEndSpheresIsOneCapsuleAndOthersAreFitted) {
  const auto m = model::loadUrdfString(
      "<robot name=\"t\"><link name=\"a\">"
      "<collision><origin xyz=\"0 0 0.2\"/><geometry><cylinder radius=\"0.05\" length=\"0.4\"/></geometry></collision>"
      "<collision><origin xyz=\"0 0 0.4\"/><geometry><sphere radius=\"0.05\"/></geometry></collision>"
      "<collision><origin xyz=\"0 0 0\"/><geometry><sphere radius=\"0.05\"/></geometry></collision>"
      "<collision><origin xyz=\"1 0 0\"/><geometry><box size=\"0.1 0.1 0.5\"/></geometry></collision>"
      "</link></robot>");
  const auto derived = collision::capsulesFromCollisionGeometry(m);
  ASSERT_EQ(derived.capsules.size(), 2u);
  const auto& cap = derived.capsules[0];
  EXPECT_NEAR(cap.radius, 0.05, 1e-12);
  EXPECT_NEAR(std::min(cap.a_L.z(), cap.b_L.z()), 0.0, 1e-12);
  EXPECT_NEAR(std::max(cap.a_L.z(), cap.b_L.z()), 0.4, 1e-12);
  // The fitted capsule covers the box's corners.
  const auto& box = derived.capsules[1];
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d corner(1.0 + ((c & 1) ? 0.05 : -0.05), (c & 2) ? 0.05 : -0.05, (c & 4) ? 0.25 : -0.25);
    const Eigen::Vector3d ab = box.b_L - box.a_L;
    const double t = std::clamp((corner - box.a_L).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
    EXPECT_LE((corner - (box.a_L + t * ab)).norm(), box.radius + 1e-12);
  }
  EXPECT_TRUE(derived.notes.empty());  // meshes: tests/unit/mesh_fit_test.cpp
}

TEST(LinkCapsules, PandaCapsulesRecognisedFromCylindersAndSpheres) {
  CAPSTACK_REQUIRE_SHARED(path, "models/panda_collision.urdf");
  const auto m = model::loadUrdfFile(path);
  int cylinders = 0, spheres = 0;
  for (const auto& l : m.links)
    for (const auto& c : l.collisions) {
      cylinders += c.kind == model::CollisionGeometry::Kind::Cylinder;
      spheres += c.kind == model::CollisionGeometry::Kind::Sphere;
    }
  const auto derived = collision::capsulesFromCollisionGeometry(m);
  EXPECT_GT(cylinders, 0);
  EXPECT_EQ(spheres, 2 * cylinders) << "the Panda's capsules are all cylinder + two spheres";
  EXPECT_EQ(static_cast<int>(derived.capsules.size()), cylinders) << "one capsule per cylinder, no fitted extras";
  EXPECT_TRUE(derived.notes.empty());
  const collision::CollisionMatrix matrix(m, {derived.capsules, {}, {}, {}, 0});
  EXPECT_GT(matrix.selfPairCount(), 0);
}

namespace {

// The generated 32-joint humanoid (tests/data/humanoid32/generate.py): a large matrix.
struct Humanoid {
  model::RobotModel model = model::loadUrdfFile(test::sourcePath("tests/data/humanoid32/humanoid32.urdf"));
  std::vector<collision::LinkCapsule> capsules =
      collision::loadCapsuleFile(test::sourcePath("tests/data/humanoid32/capsules.json"), model);
  std::vector<collision::LinkPair> disabled =
      collision::loadSrdfDisabledPairs(test::sourcePath("tests/data/humanoid32/humanoid32.srdf"));
  collision::CollisionMatrix matrix() const { return collision::CollisionMatrix(model, {capsules, disabled, {0.03, 0.12, 0.5, true}, {}, 2}); }
};

bool sameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool sameBits(const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return std::memcmp(a.data(), b.data(), sizeof(double) * 3) == 0; }

}  // namespace

// The broad phase never drops a pair within its d_i, and what it keeps is computed exactly as with
// every pair evaluated: random configurations of the 32-joint humanoid (and a ball), against the
// same matrix with the broad phase off.
TEST(CollisionMatrix, BroadPhaseNeverSkipsAPairWithinReach) {
  const Humanoid h;
  EXPECT_EQ(h.model.nq, 32);
  auto on = h.matrix();
  auto off = h.matrix();
  off.setBroadPhase(false);
  EXPECT_GE(on.selfPairCount(), 800);
  EXPECT_LE(on.selfPairCount(), 900);
  ASSERT_TRUE(on.setParams(5, {0.03, 0.2, 1.0, false}) && off.setParams(5, {0.03, 0.2, 1.0, false}));  // disabled
  ASSERT_TRUE(on.setParams(7, {0.05, 0.4, 1.0, true}) && off.setParams(7, {0.05, 0.4, 1.0, true}));    // wider reach
  kinematics::KinematicsData kin(h.model);
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-0.2, 1.0);
  std::uint64_t culled = 0, within = 0;
  for (int trial = 0; trial < 150; ++trial) {
    Eigen::VectorXd q(h.model.nq);
    for (int i = 0; i < h.model.nq; ++i) q[i] = std::uniform_real_distribution<double>(h.model.q_lower[i], h.model.q_upper[i])(rng);
    kinematics::forwardKinematics(h.model, kin, q);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = Eigen::Vector3d(u(rng), u(rng) - 0.4, 2.0 * u(rng));
    for (auto* m : {&on, &off}) {
      m->setObject("ball", geometry::Sphere{0.1}, X);
      m->update(kin);
    }
    const std::vector<int> cand = on.candidates();
    ASSERT_TRUE(std::is_sorted(cand.begin(), cand.end()));
    EXPECT_EQ(off.candidates().size(), cand.size() + on.tickCounters().culled);
    for (int k = 0; k < on.pairCount(); ++k) {
      if (!on.isLive(k)) {
        EXPECT_FALSE(std::binary_search(cand.begin(), cand.end(), k)) << k;
        continue;
      }
      const auto& exact = off.evaluate(k);
      ASSERT_FALSE(exact.culled);
      const bool kept = std::binary_search(cand.begin(), cand.end(), k);
      const auto& r = on.evaluate(k);
      ASSERT_EQ(r.culled, !kept) << on.pairs()[static_cast<std::size_t>(k)].name;
      if (!kept) {
        ++culled;
        EXPECT_GT(exact.distance, on.params(k).d_i) << on.pairs()[static_cast<std::size_t>(k)].name;
        EXPECT_LE(r.distance, exact.distance + 1e-12);  // the culled distance is a lower bound (to rounding)
        continue;
      }
      within += exact.distance < on.params(k).d_i;
      EXPECT_TRUE(sameBits(r.distance, exact.distance)) << k;
      EXPECT_TRUE(sameBits(r.p_WA, exact.p_WA)) << k;
      EXPECT_TRUE(sameBits(r.p_WB, exact.p_WB)) << k;
      if (exact.normal_well_defined) {
        EXPECT_TRUE(sameBits(r.nhat_BA_W, exact.nhat_BA_W)) << k;
      }
    }
    EXPECT_EQ(on.tickCounters().evaluated + on.tickCounters().culled, off.tickCounters().evaluated);
  }
  // Most pairs are far apart in most configurations, and many are within reach somewhere.
  EXPECT_GT(culled, 150u * 850u / 2u);
  EXPECT_GT(within, 1000u);
}

// With the broad phase on or off, the controller commands the same joint velocities, bit for bit:
// the collision rows come from the same pairs in the same order.
TEST(CollisionMatrix, BroadPhaseDoesNotChangeTheControl) {
  const auto scenario = scenario::loadScenario(test::sourcePath("tests/data/humanoid32/scenario.json"));
  auto on = scenario::buildController(scenario);
  auto off = scenario::buildController(scenario);
  off->collisions().setBroadPhase(false);
  std::uint64_t culled = 0, rows = 0;
  for (int k = 0; k < 300; ++k) {
    const double t = k * 0.01;
    for (auto* c : {on.get(), off.get()}) {
      auto* left = dynamic_cast<tasks::FrameTask*>(c->stack().find("left_wrist"));
      auto* right = dynamic_cast<tasks::FrameTask*>(c->stack().find("right_wrist"));
      ASSERT_TRUE(left && right);
      // The hands sweep across the chest and down to the thighs: collision rows come and go.
      left->setTargetPosition({0.3 + 0.1 * std::sin(0.7 * t), 0.1 - 0.35 * std::sin(0.5 * t), 0.95 + 0.2 * std::cos(0.4 * t)});
      right->setTargetPosition({0.3 + 0.1 * std::cos(0.7 * t), -0.1 + 0.35 * std::sin(0.5 * t), 0.9 + 0.2 * std::sin(0.3 * t)});
      c->tick(0.01);
    }
    ASSERT_EQ(on->qdot().size(), off->qdot().size());
    ASSERT_EQ(std::memcmp(on->qdot().data(), off->qdot().data(), sizeof(double) * static_cast<std::size_t>(on->qdot().size())), 0)
        << "tick " << k;
    culled += on->collisions().tickCounters().culled;
    rows += static_cast<std::uint64_t>(on->problem().levels[1].rows());
  }
  EXPECT_EQ(off->collisions().totalCounters().culled, 0u);
  EXPECT_GT(culled, 300u * 600u);  // most pairs never computed
  EXPECT_GT(rows, 0u);             // and some rows were there to agree on
}
