// The `mujoco` backend on the bundled robot: the generated MJCF compiles and matches the model,
// MuJoCo's forward kinematics of its qpos equals capstack's, its contact detection agrees with
// capstack's distances, and motion-quality drives with the loop closed on the simulated
// (measured) q keep the margins by MuJoCo's own geometry, within servo torque limits.
#include "robot/backend.hpp"
#include "robot/mujoco_robot.hpp"

#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/urdf_dynamics.hpp"
#include "demo_controller.hpp"

#include <gtest/gtest.h>
#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <variant>

using namespace capstack;
using namespace capstack::server;

namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif
#else
constexpr bool kSanitized = false;
#endif

constexpr double kDt = 0.002;  // 500 Hz
// The documented tracking bound (docs/configuration.md, "Robot backends"): p99 over the ticks of
// the largest joint's |q_measured − q_commanded| one control period after the command.
constexpr double kTrackingP99 = 1e-3;  // [rad]

std::unique_ptr<controller::Controller> demo() { return scenario::buildController(test::demoScenario()); }

std::unique_ptr<MujocoRobot> mujoco(const controller::Controller& c) {
  return std::make_unique<MujocoRobot>(c.model(), c.collisions(), mujocoOptions(nlohmann::json::object(), c.model(), "robot.mujoco"),
                                       kDt, c.q());
}

Eigen::VectorXd randomConfiguration(const model::RobotModel& m, std::mt19937& rng) {
  Eigen::VectorXd q(m.nq);
  for (int i = 0; i < m.nq; ++i) {
    const double lo = std::isfinite(m.q_lower[i]) ? m.q_lower[i] : -M_PI, hi = std::isfinite(m.q_upper[i]) ? m.q_upper[i] : M_PI;
    q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
  }
  return q;
}

Eigen::Isometry3d bodyPose(const mjModel* m, const mjData* d, const std::string& name) {
  const int b = mj_name2id(m, mjOBJ_BODY, name.c_str());
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    X.translation()[r] = d->xpos[3 * b + r];
    for (int c = 0; c < 3; ++c) X.linear()(r, c) = d->xmat[9 * b + 3 * r + c];
  }
  return X;
}

// A capsule geom's segment end points from MuJoCo's geom frame (its z axis, size[1] half-length).
std::pair<Eigen::Vector3d, Eigen::Vector3d> geomSegment(const mjModel* m, const mjData* d, int g) {
  const Eigen::Vector3d p(d->geom_xpos[3 * g], d->geom_xpos[3 * g + 1], d->geom_xpos[3 * g + 2]);
  if (m->geom_type[g] == mjGEOM_SPHERE) return {p, p};
  const Eigen::Vector3d z(d->geom_xmat[9 * g + 2], d->geom_xmat[9 * g + 5], d->geom_xmat[9 * g + 8]);
  return {p - m->geom_size[3 * g + 1] * z, p + m->geom_size[3 * g + 1] * z};
}

// Distances by MuJoCo's own collision detection: each contact of an explicit pair carries the
// signed distance of its geoms (detected within the pair's margin, d_s + detection margin).
class ContactMonitor {
 public:
  ContactMonitor(const controller::Controller& c, const MujocoRobot& robot) : robot_(robot), scratch_(mj_makeData(robot.mjModel())) {
    const auto& cm = c.collisions();
    for (int p = 0; p < cm.pairCount(); ++p) {
      const auto& pair = cm.pairs()[static_cast<std::size_t>(p)];
      const int g1 = robot.capsuleGeoms()[static_cast<std::size_t>(pair.a)];
      const int g2 = pair.isObjectPair() ? robot.objectGeoms()[static_cast<std::size_t>(pair.object)]
                                         : robot.capsuleGeoms()[static_cast<std::size_t>(pair.b)];
      pair_of_[{std::min(g1, g2), std::max(g1, g2)}] = p;
    }
  }
  ~ContactMonitor() { mj_deleteData(scratch_); }
  ContactMonitor(const ContactMonitor&) = delete;
  ContactMonitor& operator=(const ContactMonitor&) = delete;

  // The simulation's current state, collided on a copy (the backend's data stays untouched).
  void observe(const controller::Controller& c, double t) {
    const mjModel* m = robot_.mjModel();
    mj_copyData(scratch_, m, robot_.mjData());
    mj_forward(m, scratch_);
    const auto& cm = c.collisions();
    for (int k = 0; k < scratch_->ncon; ++k) {
      const mjContact& con = scratch_->contact[k];
      const auto it = pair_of_.find({std::min(con.geom1, con.geom2), std::max(con.geom1, con.geom2)});
      if (it == pair_of_.end()) {
        ++unexpected_contacts;
        continue;
      }
      const int p = it->second;
      if (!cm.isLive(p)) continue;
      const double margin = con.dist - cm.params(p).d_s;
      if (con.dist < 0.0) ++protected_contacts;
      if (margin < min_margin) min_margin = margin, worst_pair = cm.pairs()[static_cast<std::size_t>(p)].name, worst_time = t;
    }
  }

  double min_margin = 1e9, worst_time = 0.0;
  std::string worst_pair;
  int protected_contacts = 0, unexpected_contacts = 0;

 private:
  const MujocoRobot& robot_;
  mjData* scratch_;
  std::map<std::pair<int, int>, int> pair_of_;
};

struct DriveResult {
  double min_margin = 0.0, tracking_p99 = 0.0, tracking_max = 0.0, effort_ratio = 0.0;
  int protected_contacts = 0;
  bool finite = true;
};

// The server's tick order: measure, tick on the measurement, move the obstacles, command.
template <class Drive>
DriveResult drive(controller::Controller& c, MujocoRobot& robot, double seconds, Drive set_targets, const char* what,
                  const std::string& csv_name) {
  ContactMonitor mon(c, robot);
  Eigen::VectorXd q_measured(c.model().nq), q_commanded = c.q();
  std::vector<double> tracking;
  std::ofstream csv(test::artifactPath(csv_name));
  csv << "t,min_margin,tracking_error\n";
  robot.resetStats();
  const int ticks = static_cast<int>(std::lround(seconds / kDt));
  for (int k = 0; k < ticks; ++k) {
    const double t = k * kDt;
    robot.read(q_measured);
    if (k > 0) tracking.push_back((q_measured - q_commanded).cwiseAbs().maxCoeff());
    EXPECT_TRUE(c.setMeasuredConfiguration(q_measured)) << "t = " << t;
    set_targets(t);
    c.tick(kDt);
    EXPECT_EQ(c.lastReport().status, solver::Status::Solved) << "t = " << t;
    robot.syncObjects(c.collisions());
    robot.write(c.q(), c.qdot());
    q_commanded = c.q();
    mon.observe(c, t);
    if (k % 10 == 0) csv << t << "," << mon.min_margin << "," << (tracking.empty() ? 0.0 : tracking.back()) << "\n";
  }
  DriveResult r;
  r.min_margin = mon.min_margin;
  r.protected_contacts = mon.protected_contacts;
  std::sort(tracking.begin(), tracking.end());
  r.tracking_p99 = tracking[static_cast<std::size_t>(0.99 * static_cast<double>(tracking.size() - 1))];
  r.tracking_max = tracking.back();
  r.effort_ratio = robot.stats().max_effort_ratio;
  r.finite = robot.stats().finite;
  const int j = robot.stats().max_effort_joint;
  std::printf("[mujoco] %s, %.1f s: min d - d_s %+.2f mm (%s, t = %.2f s), protected contacts %d, tracking p99 %.2e rad (max %.2e), "
              "peak servo force %.0f %% of its limit (%s)\n",
              what, seconds, mon.min_margin * 1e3, mon.worst_pair.c_str(), mon.worst_time, mon.protected_contacts, r.tracking_p99,
              r.tracking_max, r.effort_ratio * 100, j >= 0 ? c.model().q_names[static_cast<std::size_t>(j)].c_str() : "-");
  EXPECT_EQ(mon.unexpected_contacts, 0) << "contacts outside the collision matrix's pairs";
  return r;
}

void expectGood(const DriveResult& r) {
  EXPECT_TRUE(r.finite);
  EXPECT_GE(r.min_margin, -1e-3) << "min d - d_s by MuJoCo's contacts";
  EXPECT_EQ(r.protected_contacts, 0);
  EXPECT_LT(r.tracking_p99, kTrackingP99);
  EXPECT_LE(r.effort_ratio, 1.0) << "a servo saturated";
}

double driveSeconds(double seconds) { return kSanitized ? 0.2 : seconds; }

}  // namespace

TEST(MujocoBackend, MjcfCompilesAndMatchesTheModel) {
  auto c = demo();
  auto robot = mujoco(*c);
  const mjModel* m = robot->mjModel();
  const auto& model = c->model();
  const auto& cm = c->collisions();
  const auto dyn = model::loadUrdfDynamics(model);
  // The world body is the root link; one mocap body per object slot.
  EXPECT_EQ(m->nbody, static_cast<int>(model.links.size() + cm.objects().size()));
  EXPECT_EQ(m->nmocap, static_cast<int>(cm.objects().size()));
  int moving = 0;
  for (const auto& j : model.joints) moving += j.type == model::JointType::Fixed ? 0 : 1;
  EXPECT_EQ(m->njnt, moving);
  EXPECT_EQ(m->nu, model.nq);
  EXPECT_EQ(m->ngeom, static_cast<int>(cm.capsules().size() + cm.objects().size()));
  EXPECT_EQ(m->npair, cm.pairCount());
  for (std::size_t l = 1; l < model.links.size(); ++l) {
    const int b = mj_name2id(m, mjOBJ_BODY, model.links[l].name.c_str());
    ASSERT_GE(b, 0) << model.links[l].name;
    if (dyn.links[l].present) {
      EXPECT_DOUBLE_EQ(m->body_mass[b], dyn.links[l].mass) << model.links[l].name;
    }
  }
  for (int i = 0; i < model.nq; ++i) {
    const int j = mj_name2id(m, mjOBJ_JOINT, model.q_names[static_cast<std::size_t>(i)].c_str());
    ASSERT_GE(j, 0);
    EXPECT_EQ(m->jnt_limited[j], 1);
    EXPECT_DOUBLE_EQ(m->jnt_range[2 * j], model.q_lower[i]);
    EXPECT_DOUBLE_EQ(m->jnt_range[2 * j + 1], model.q_upper[i]);
    const int a = mj_name2id(m, mjOBJ_ACTUATOR, servoName(model.q_names[static_cast<std::size_t>(i)]).c_str());
    ASSERT_GE(a, 0);
    EXPECT_DOUBLE_EQ(m->actuator_forcerange[2 * a + 1], dyn.joints[static_cast<std::size_t>(model.q_joint[static_cast<std::size_t>(i)])].effort);
  }
  for (std::size_t k = 0; k < cm.capsules().size(); ++k) {
    const int g = robot->capsuleGeoms()[k];
    const auto& cap = cm.capsules()[k];
    EXPECT_DOUBLE_EQ(m->geom_size[3 * g], cap.radius) << cap.name;
    EXPECT_EQ(m->geom_bodyid[g], cap.link == 0 ? 0 : mj_name2id(m, mjOBJ_BODY, model.links[static_cast<std::size_t>(cap.link)].name.c_str()));
    if (m->geom_type[g] == mjGEOM_CAPSULE) {
      EXPECT_NEAR(2 * m->geom_size[3 * g + 1], (cap.b_L - cap.a_L).norm(), 1e-12) << cap.name;
    }
  }
  // The document is what --write-mjcf writes: it compiles again on its own.
  const std::string path = test::artifactPath("reemh.mjcf.xml");
  std::ofstream(path) << robot->mjcf();
  char error[512] = "";
  mjModel* again = mj_loadXML(path.c_str(), nullptr, error, sizeof error);
  ASSERT_NE(again, nullptr) << error;
  EXPECT_EQ(again->nbody, m->nbody);
  mj_deleteModel(again);
}

TEST(MujocoBackend, ConfigurationErrorsNameTheKey) {
  auto c = demo();
  const auto& m = c->model();
  auto message = [&](const char* text) {
    try {
      mujocoOptions(nlohmann::json::parse(text), m, "robot.mujoco");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_EQ(message(R"({"kp": {"elbow": 3}})"), "robot.mujoco.kp: unknown joint 'elbow'");
  EXPECT_EQ(message(R"({"kp": -1})"), "robot.mujoco.kp.torso_1_joint: must be > 0");
  EXPECT_EQ(message(R"({"stiffness": 1})"), "robot.mujoco: unknown key 'stiffness'");
  EXPECT_EQ(message(R"({"gravity": [0, 0]})"), "robot.mujoco.gravity: expected [x, y, z]");
  EXPECT_EQ(message(R"({"bias_compensation": 1})"), "robot.mujoco.bias_compensation: expected true or false");
  const auto o = mujocoOptions(nlohmann::json::parse(R"({"kp": {"default": 50, "torso_1_joint": 900}, "kv": 2})"), m, "robot.mujoco");
  EXPECT_EQ(o.mjcf.kp[m.qIndex("torso_1_joint")], 900.0);
  EXPECT_EQ(o.mjcf.kp[m.qIndex("arm_left_1_joint")], 50.0);
  EXPECT_EQ(o.mjcf.kv[m.qIndex("arm_left_1_joint")], 2.0);
  EXPECT_EQ(o.mjcf.effort[m.qIndex("arm_left_1_joint")], 40.0);  // the URDF's
  EXPECT_THROW(makeRobot("ode", BackendConfig{}, *c, kDt), std::invalid_argument);
  const std::string path = test::artifactPath("backend_scenario.json");
  std::ofstream(path) << R"({"robot": {"backend": "gazebo"}})";
  EXPECT_THROW(loadBackendConfig(path), std::invalid_argument);
  std::ofstream(path) << R"({"robot": {"backend": "mujoco", "mujoco": {"kv": 3}}})";
  const BackendConfig bc = loadBackendConfig(path);
  EXPECT_EQ(bc.backend, "mujoco");
  EXPECT_EQ(bc.mujoco["kv"], 3);
  EXPECT_EQ(loadBackendConfig(test::sourcePath("models/reemh/scenario.json")).backend, "kinematic");
}

TEST(MujocoBackend, ForwardKinematicsEqualsCapstacks) {
  auto c = demo();
  auto robot = mujoco(*c);
  const mjModel* m = robot->mjModel();
  const auto& model = c->model();
  kinematics::KinematicsData kin(model);
  auto& cm = c->collisions();
  std::mt19937 rng(5);
  double worst = 0.0;
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::VectorXd q = randomConfiguration(model, rng);
    robot->place(q);
    Eigen::VectorXd q_read(model.nq);
    ASSERT_TRUE(robot->read(q_read));
    EXPECT_EQ(q_read, q);
    kinematics::forwardKinematics(model, kin, q);
    cm.update(kin);
    for (std::size_t l = 1; l < model.links.size(); ++l) {
      const Eigen::Isometry3d X = bodyPose(m, robot->mjData(), model.links[l].name);
      worst = std::max(worst, (X.translation() - kin.X_WL[l].translation()).norm());
      EXPECT_LT((X.translation() - kin.X_WL[l].translation()).norm(), 1e-9) << model.links[l].name;
      EXPECT_LT((X.linear() - kin.X_WL[l].linear()).norm(), 1e-9) << model.links[l].name;
    }
    for (std::size_t k = 0; k < cm.capsules().size(); ++k) {
      const auto [a, b] = geomSegment(m, robot->mjData(), robot->capsuleGeoms()[k]);
      const int ci = static_cast<int>(k);
      // fromto may flip the segment's direction.
      const double err = std::min((a - cm.segmentStart(ci)).norm() + (b - cm.segmentEnd(ci)).norm(),
                                  (b - cm.segmentStart(ci)).norm() + (a - cm.segmentEnd(ci)).norm());
      EXPECT_LT(err, 1e-9) << cm.capsules()[k].name;
    }
  }
  std::printf("[mujoco] forward kinematics: largest link position difference %.2e m over 50 configurations\n", worst);
}

// A small robot with what the bundled one lacks: a prismatic joint, a mimic joint (an equality
// in MuJoCo), a rotated inertial frame, a link without an inertial, damping and friction, a fixed
// tool link and a sphere-shaped capsule.
TEST(MujocoBackend, MimicPrismaticAndFixedJoints) {
  const std::string urdf = test::artifactPath("mjcf_features.urdf");
  std::ofstream(urdf) << R"(<robot name="features">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.01 0.02 0.1" rpy="0.2 0.1 -0.3"/><mass value="2"/>
    <inertia ixx="0.03" ixy="0.001" ixz="0" iyy="0.04" iyz="0.002" izz="0.02"/></inertial></link>
  <link name="l2"/>
  <link name="l3"><inertial><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <link name="tool"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.5" rpy="0.3 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="20" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0.1 0 0.2"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="0.3" effort="50" velocity="0.5"/><dynamics damping="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0.1 0" rpy="0 0.5 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="5" velocity="1"/><mimic joint="j1" multiplier="-2" offset="0.1"/>
    <dynamics damping="0.5" friction="0.1"/></joint>
  <joint name="fix" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0 0 0.15" rpy="0 0 1"/></joint>
</robot>)";
  const model::RobotModel m = model::loadUrdfFile(urdf);
  collision::CollisionSetup setup;
  setup.capsules = collision::parseCapsules(R"({"format": "capstack.capsules/1", "capsules": [
    {"name": "c1", "link": "l1", "a": [0, 0, 0], "b": [0, 0, 0.2], "radius": 0.04},
    {"name": "c3", "link": "l3", "a": [0, 0, 0], "b": [0.1, 0, 0.1], "radius": 0.03},
    {"name": "tip", "link": "tool", "a": [0, 0, 0.02], "b": [0, 0, 0.02], "radius": 0.02}]})", m);
  setup.object_capacity = 2;
  collision::CollisionMatrix cm(m, setup);
  MujocoRobot robot(m, cm, mujocoOptions(nlohmann::json::object(), m, "robot.mujoco"), kDt, m.neutralConfiguration());
  const mjModel* mm = robot.mjModel();
  EXPECT_EQ(mm->njnt, 3);
  EXPECT_EQ(mm->nu, 2);  // the mimic joint has no servo
  EXPECT_EQ(mm->neq, 1);
  EXPECT_EQ(mm->jnt_type[mj_name2id(mm, mjOBJ_JOINT, "j2")], mjJNT_SLIDE);
  EXPECT_DOUBLE_EQ(mm->dof_damping[mm->jnt_dofadr[mj_name2id(mm, mjOBJ_JOINT, "j2")]], 2.0);
  EXPECT_DOUBLE_EQ(mm->dof_frictionloss[mm->jnt_dofadr[mj_name2id(mm, mjOBJ_JOINT, "j3")]], 0.1);
  EXPECT_DOUBLE_EQ(mm->body_mass[mj_name2id(mm, mjOBJ_BODY, "l1")], 2.0);
  EXPECT_EQ(mm->geom_type[robot.capsuleGeoms()[2]], mjGEOM_SPHERE);
  // The inertia about the centre of mass: MuJoCo's principal axes and moments reproduce the URDF's tensor.
  {
    const int b = mj_name2id(mm, mjOBJ_BODY, "l1");
    const Eigen::Quaterniond qi(mm->body_iquat[4 * b], mm->body_iquat[4 * b + 1], mm->body_iquat[4 * b + 2], mm->body_iquat[4 * b + 3]);
    const Eigen::Matrix3d I_mj = qi.toRotationMatrix() * Eigen::Vector3d(mm->body_inertia[3 * b], mm->body_inertia[3 * b + 1], mm->body_inertia[3 * b + 2]).asDiagonal() *
                                 qi.toRotationMatrix().transpose();
    Eigen::Matrix3d I_urdf;
    I_urdf << 0.03, 0.001, 0, 0.001, 0.04, 0.002, 0, 0.002, 0.02;
    const Eigen::Matrix3d R = (Eigen::AngleAxisd(-0.3, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX())).toRotationMatrix();
    EXPECT_LT((I_mj - R * I_urdf * R.transpose()).norm(), 1e-7);  // MuJoCo diagonalises iteratively
    EXPECT_NEAR(mm->body_ipos[3 * b + 2], 0.1, 1e-12);
  }
  kinematics::KinematicsData kin(m);
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd q = randomConfiguration(m, rng);
    robot.place(q);
    kinematics::forwardKinematics(m, kin, q);
    cm.update(kin);
    for (std::size_t l = 1; l < m.links.size(); ++l) {
      const Eigen::Isometry3d X = bodyPose(mm, robot.mjData(), m.links[l].name);
      EXPECT_LT((X.matrix() - kin.X_WL[l].matrix()).norm(), 1e-9) << m.links[l].name;
    }
    for (std::size_t k = 0; k < cm.capsules().size(); ++k) {
      const auto [a, b] = geomSegment(mm, robot.mjData(), robot.capsuleGeoms()[k]);
      const int ci = static_cast<int>(k);
      EXPECT_LT(std::min((a - cm.segmentStart(ci)).norm() + (b - cm.segmentEnd(ci)).norm(),
                         (b - cm.segmentStart(ci)).norm() + (a - cm.segmentEnd(ci)).norm()), 1e-9)
          << cm.capsules()[k].name;
    }
  }
  // The servos hold the robot still against gravity at a commanded configuration.
  Eigen::VectorXd q = m.neutralConfiguration();
  q[m.qIndex("j1")] = 0.4;
  q[m.qIndex("j2")] = 0.1;
  robot.place(q);
  Eigen::VectorXd measured(m.nq);
  for (int k = 0; k < 250; ++k) robot.write(q, Eigen::VectorXd::Zero(m.nq));
  robot.read(measured);
  EXPECT_LT((measured - q).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_TRUE(robot.stats().finite);
}

// MuJoCo's contact distances (the monitor below relies on them) equal capstack's exact ones, for
// robot pairs and for an obstacle moved as a mocap body.
TEST(MujocoBackend, ContactDistancesAgreeWithCapstack) {
  auto c = demo();
  auto robot = mujoco(*c);
  auto& cm = c->collisions();
  const auto& model = c->model();
  kinematics::KinematicsData kin(model);
  std::mt19937 rng(11);
  mjData* d = mj_makeData(robot->mjModel());
  int compared = 0, compared_objects = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const Eigen::VectorXd q = randomConfiguration(model, rng);
    kinematics::forwardKinematics(model, kin, q);
    cm.update(kin);
    // A sphere next to a random capsule, then a box.
    const auto cap = static_cast<int>(rng() % cm.capsules().size());
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = cm.segmentStart(cap) + Eigen::Vector3d(0.0, 0.0, cm.capsules()[static_cast<std::size_t>(cap)].radius + 0.06);
    if (trial % 2 == 0) cm.setObject("probe", geometry::Sphere{0.04}, X);
    else cm.setObject("probe", geometry::Box{{0.05, 0.08, 0.06}}, X);
    robot->place(q);
    robot->syncObjects(cm);
    mj_copyData(d, robot->mjModel(), robot->mjData());
    mj_forward(robot->mjModel(), d);
    std::map<int, double> nearest;  // pair -> smallest contact distance
    for (int k = 0; k < d->ncon; ++k) {
      const mjContact& con = d->contact[k];
      for (int p = 0; p < cm.pairCount(); ++p) {
        const auto& pair = cm.pairs()[static_cast<std::size_t>(p)];
        const int g1 = robot->capsuleGeoms()[static_cast<std::size_t>(pair.a)];
        const int g2 = pair.isObjectPair() ? robot->objectGeoms()[static_cast<std::size_t>(pair.object)]
                                           : robot->capsuleGeoms()[static_cast<std::size_t>(pair.b)];
        if ((con.geom1 == g1 && con.geom2 == g2) || (con.geom1 == g2 && con.geom2 == g1)) {
          const auto it = nearest.find(p);
          nearest[p] = it == nearest.end() ? con.dist : std::min(it->second, con.dist);
        }
      }
    }
    for (const auto& [p, dist] : nearest) {
      if (!cm.isLive(p)) continue;
      const double ours = cm.evaluate(p).distance;
      if (dist < 0.0 || ours < 0.0) continue;  // penetration depths are defined differently
      // MuJoCo's capsule–box distance is approximate; its sphere and capsule distances are exact.
      const bool box = cm.pairs()[static_cast<std::size_t>(p)].isObjectPair() && trial % 2 == 1;
      EXPECT_NEAR(dist, ours, box ? 2e-3 : 1e-9) << cm.pairs()[static_cast<std::size_t>(p)].name;
      ++compared;
      compared_objects += cm.pairs()[static_cast<std::size_t>(p)].isObjectPair() ? 1 : 0;
    }
    cm.removeObject("probe");
  }
  mj_deleteData(d);
  std::printf("[mujoco] contact distances: %d pairs compared (%d with the obstacle)\n", compared, compared_objects);
  EXPECT_GT(compared_objects, 20);
  EXPECT_GT(compared, compared_objects);
}

// Motion-quality drives (tests/unit/motion_quality_test.cpp) on the physics with the loop closed
// on the measured q.
TEST(MujocoBackend, ClosedLoopWristsIntoTheTorso) {
  auto c = demo();
  auto robot = mujoco(*c);
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  const auto r = drive(*c, *robot, driveSeconds(3.0), [&](double) {
    left.setTargetPosition({0.0, -0.1, 1.23});
    right.setTargetPosition({0.0, 0.1, 1.23});
  }, "wrists held inside the torso", "mujoco_wrists_inside_torso.csv");
  expectGood(r);
  if (!kSanitized) {
    EXPECT_LT(r.min_margin, 0.01) << "the targets must press the arms against the body";
  }
}

TEST(MujocoBackend, ClosedLoopWristsIntoEachOther) {
  auto c = demo();
  auto robot = mujoco(*c);
  auto& left = test::frameTask(*c, "left_wrist");
  auto& right = test::frameTask(*c, "right_wrist");
  const auto r = drive(*c, *robot, driveSeconds(3.0), [&](double t) {
    const double s = std::min(1.0, t / 1.5);
    left.setTargetPosition({0.40, 0.25 - 0.45 * s, 1.10});
    right.setTargetPosition({0.40, -0.25 + 0.45 * s, 1.10});
  }, "wrists driven into each other", "mujoco_wrists_into_each_other.csv");
  expectGood(r);
  if (!kSanitized) {
    EXPECT_LT(r.min_margin, 0.01) << "the hands must actually meet";
  }
}

TEST(MujocoBackend, ClosedLoopWristThroughAStaticSphere) {
  auto c = demo();
  auto robot = mujoco(*c);
  auto& left = test::frameTask(*c, "left_wrist");
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(0.76, 0.36, 1.05);
  c->collisions().setObject("obstacle", geometry::Sphere{0.08}, X);
  const Eigen::Vector3d behind = X.translation() + Eigen::Vector3d(0.2, 0.0, 0.0);
  const auto r = drive(*c, *robot, driveSeconds(3.0), [&](double) { left.setTargetPosition(behind, Eigen::Vector3d(1.0, 0.0, 0.0)); },
                       "left wrist through a static sphere", "mujoco_through_sphere.csv");
  expectGood(r);
  if (!kSanitized) {
    EXPECT_LT(r.min_margin, 0.01) << "the wrist must actually press against the obstacle";
  }
}

// The remaining static obstacles of the motion-quality drives: a capsule and a box, the left
// wrist driven through each at 1 m/s feed-forward. MuJoCo's capsule–box distance is its own
// approximation (within 2 mm of the exact one, ContactDistancesAgreeWithCapstack): the box's
// margin is checked by capstack's exact distance on MuJoCo's body poses as well.
TEST(MujocoBackend, ClosedLoopWristThroughACapsuleAndABox) {
  struct Case {
    const char* name;
    geometry::Shape shape;
    Eigen::Isometry3d X;
  };
  Eigen::Isometry3d box = Eigen::Isometry3d::Identity();
  box.translation() = Eigen::Vector3d(0.7637, 0.3583, 1.0895);
  box.linear() = Eigen::AngleAxisd(M_PI / 4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  Eigen::Isometry3d capsule = Eigen::Isometry3d::Identity();
  capsule.translation() = Eigen::Vector3d(0.76, 0.36, 1.05);
  const Case cases[] = {{"capsule", geometry::Capsule{0.05, 0.4}, capsule}, {"box", geometry::Box{{0.1, 0.3, 0.3}}, box}};
  for (const Case& cs : cases) {
    auto c = demo();
    auto robot = mujoco(*c);
    auto& left = test::frameTask(*c, "left_wrist");
    c->collisions().setObject("obstacle", cs.shape, cs.X);
    const Eigen::Vector3d behind = cs.X.translation() + Eigen::Vector3d(0.2, 0.0, 0.0);
    const auto r = drive(*c, *robot, driveSeconds(3.0), [&](double) { left.setTargetPosition(behind, Eigen::Vector3d(1.0, 0.0, 0.0)); },
                         (std::string("left wrist through a static ") + cs.name).c_str(), std::string("mujoco_through_") + cs.name + ".csv");
    const bool approximate = std::holds_alternative<geometry::Box>(cs.shape);
    EXPECT_TRUE(r.finite);
    EXPECT_EQ(r.protected_contacts, 0) << cs.name;
    EXPECT_LT(r.tracking_p99, kTrackingP99) << cs.name;
    // The box drive asks torso_2's servo for up to 122 % of its effort for a few ticks (measured,
    // MuJoCo clamps the force to the limit); tracking and margins hold regardless.
    EXPECT_LE(r.effort_ratio, approximate ? 1.3 : 1.0) << cs.name;
    EXPECT_GE(r.min_margin, approximate ? -3e-3 : -1e-3) << cs.name << ": min d - d_s by MuJoCo's contacts";
    // The exact distances at the simulated configuration (the controller's, set from MuJoCo's qpos).
    double exact = 1e9;
    auto& cm = c->collisions();
    for (int p = 0; p < cm.pairCount(); ++p)
      if (cm.pairs()[static_cast<std::size_t>(p)].isObjectPair() && cm.isLive(p))
        exact = std::min(exact, cm.evaluate(p).distance - cm.params(p).d_s);
    EXPECT_GE(exact, -1e-3) << cs.name << ": d - d_s at the end, capstack's exact distance of the measured configuration";
    if (!kSanitized) {
      EXPECT_LT(r.min_margin, 0.01) << cs.name << ": the wrist must actually press against the obstacle";
    }
  }
}

// An obstacle moving as a MuJoCo mocap body: a sphere at 0.5 m/s towards the resting right
// wrist, stopping 5 cm past it (tests/unit/motion_quality_test.cpp, SphereMovingTowardsTheArm;
// Knese 2014, Fig. 6.11, with the obstacle's velocity term).
TEST(MujocoBackend, ClosedLoopSphereMovingTowardsTheArm) {
  auto c = demo();
  auto robot = mujoco(*c);
  auto& right = test::frameTask(*c, "right_wrist");
  c->tick(kDt);
  const Eigen::Vector3d rest = right.current().translation();
  right.setTargetPosition(rest);
  const Eigen::Vector3d from = rest + Eigen::Vector3d(0.0, -0.6, 0.0), stop = rest + Eigen::Vector3d(0.0, 0.05, 0.0);
  const double speed = 0.5;
  const auto r = drive(*c, *robot, driveSeconds(3.0), [&](double t) {
    const double travel = std::min(speed * t, (stop - from).norm());
    const bool moving = speed * t < (stop - from).norm();
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = from + travel * Eigen::Vector3d::UnitY();
    c->collisions().setObject("ball", geometry::Sphere{0.05}, X, moving ? Eigen::Vector3d(0.0, speed, 0.0) : Eigen::Vector3d::Zero());
  }, "sphere at 0.5 m/s towards the right arm", "mujoco_moving_sphere.csv");
  expectGood(r);
  if (!kSanitized) {
    EXPECT_LT(r.min_margin, 0.05) << "the ball must actually come close";
  }
}
