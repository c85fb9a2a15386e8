// The hot paths allocate nothing: forward kinematics + Jacobians, a collision-matrix update and
// evaluation, a whole controller tick (after the first tick sized the solver), and a skeleton
// frame retargeted into the multi-point task.
// A replaced global operator new counts allocations while a guard is alive.
#include "capstack/collision/collision_matrix.hpp"
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/retargeting/retargeter.hpp"
#include "capstack/tasks/multi_point_task.hpp"
#include "demo_controller.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

// GCC pairs our malloc-based new with free through inlining and warns; the pairing is correct.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void* operator new(std::size_t size, std::align_val_t align) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1, std::memory_order_relaxed);
  const std::size_t a = static_cast<std::size_t>(align);
  if (void* p = std::aligned_alloc(a, (size + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t size, std::align_val_t align) { return operator new(size, align); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }

namespace {

class CountAllocations {
 public:
  CountAllocations() {
    g_allocations = 0;
    g_counting = true;
  }
  ~CountAllocations() { g_counting = false; }
  long count() const { return g_allocations.load(); }
};

}  // namespace

using namespace capstack;

TEST(NoAllocation, CounterSeesAllocations) {
  static std::vector<int>* volatile sink = nullptr;  // volatile: the allocation cannot be elided
  CountAllocations guard;
  sink = new std::vector<int>(100);
  delete sink;
  EXPECT_GE(guard.count(), 1) << "the counting allocator must be in effect, or the other tests prove nothing";
}

TEST(NoAllocation, KinematicsAndJacobians) {
  const auto m = model::loadUrdfFile(test::demoUrdf());
  kinematics::KinematicsData kin(m);
  kinematics::Matrix6X J(6, m.nq);
  const Eigen::VectorXd q = m.neutralConfiguration();
  const int wrist = m.requireLink("arm_right_tool_link");
  CountAllocations guard;
  for (int i = 0; i < 10; ++i) {
    kinematics::forwardKinematics(m, kin, q);
    kinematics::pointJacobian(m, kin, wrist, kin.X_WL[static_cast<std::size_t>(wrist)].translation(), J);
  }
  EXPECT_EQ(guard.count(), 0);
}

TEST(NoAllocation, CollisionMatrixUpdateAndEvaluation) {
  auto c = scenario::buildController(test::demoScenario());
  auto& m = c->collisions();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.4, -0.3, 1.0);
  m.setObject("ball", geometry::Sphere{0.05}, X);
  X.translation() = Eigen::Vector3d(0.4, 0.3, 1.0);
  m.setObject("crate", geometry::Box{Eigen::Vector3d(0.2, 0.3, 0.1)}, X);
  m.update(c->kinematics());
  m.evaluateAll();  // first use may size FCL's internals
  CountAllocations guard;
  for (int i = 0; i < 10; ++i) {
    m.update(c->kinematics());
    m.evaluateAll();
  }
  EXPECT_EQ(guard.count(), 0);
}

TEST(NoAllocation, ControllerTick) {
  auto c = scenario::buildController(test::demoScenario());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.35, -0.3, 0.95);
  c->collisions().setObject("ball", geometry::Sphere{0.05}, X, Eigen::Vector3d(0.0, 0.1, 0.0));
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  for (int i = 0; i < 5; ++i) c->tick(0.002);  // sizes the solver for this stack
  CountAllocations guard;
  for (int i = 0; i < 500; ++i) {
    const double t = i * 0.002;
    left.setTargetPosition({0.3, 0.1 - 0.3 * std::sin(2.0 * t), 1.1});
    right.setTargetPosition({0.3, -0.1 + 0.3 * std::sin(2.0 * t), 1.0});
    c->tick(0.002);
  }
  EXPECT_EQ(guard.count(), 0);
  EXPECT_GT(c->collisions().totalCounters().evaluated, 0u);
}

TEST(NoAllocation, SkeletonFrameRetargetedIntoTheMultiPointTask) {
  auto c = scenario::buildController(test::demoScenario());
  auto* task = dynamic_cast<tasks::MultiPointTask*>(c->stack().find("skeleton"));
  ASSERT_NE(task, nullptr) << "the demo scenario has a multi-point skeleton task";
  retargeting::Retargeter rt(c->model(), retargeting::RetargetConfig{});
  std::vector<Eigen::Vector3d> mp(33, Eigen::Vector3d::Zero());
  const auto axes = retargeting::defaultAxes(retargeting::SkeletonFormat::MediaPipePose);
  auto frame = [&](int i) {
    // MediaPipe world landmarks (y down, facing the camera): shoulders, hips, arms waving.
    const double s = 0.1 * std::sin(0.2 * i);
    mp[11] = {0.2, -0.45, 0}; mp[12] = {-0.2, -0.45, 0}; mp[23] = {0.1, 0, 0}; mp[24] = {-0.1, 0, 0};
    mp[13] = {0.25, -0.2, -0.1}; mp[14] = {-0.25, -0.2, -0.1};
    mp[15] = {0.3, -0.2 + s, -0.35}; mp[16] = {-0.3, -0.2 - s, -0.35};
    return retargeting::fromKeypoints(retargeting::SkeletonFormat::MediaPipePose, mp, {}, axes, false, i / 30.0);
  };
  for (int i = 0; i < 70; ++i) rt.update(frame(i), c->kinematics());  // fills the median windows
  for (int i = 0; i < 5; ++i) c->tick(0.002);
  CountAllocations guard;
  for (int i = 70; i < 200; ++i) {
    const auto& out = rt.update(frame(i), c->kinematics());
    for (int a = 0; a < 2; ++a) {
      const auto& arm = out.arms[static_cast<std::size_t>(a)];
      if (arm.elbow) task->setTarget(2 * a, *arm.elbow, arm.elbow_velocity);
      if (arm.wrist) task->setTarget(2 * a + 1, *arm.wrist, arm.wrist_velocity);
    }
    for (int k = 0; k < 16; ++k) c->tick(0.002);
  }
  EXPECT_EQ(guard.count(), 0);
  EXPECT_TRUE(task->hasTarget(1) && task->hasTarget(3));
}
