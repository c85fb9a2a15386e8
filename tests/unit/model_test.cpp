// Robot model loading: the demo robot, the Panda, joint kinds and every broken-input error.
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/model/joint_locking.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/scenario/scenario.hpp"
#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

namespace fs = std::filesystem;

using capstack::model::CollisionGeometry;
using capstack::model::JointType;
using capstack::model::loadUrdfFile;
using capstack::model::loadUrdfString;
using capstack::model::ModelError;
using ::testing::HasSubstr;

namespace {

std::string robot(const std::string& body) { return "<robot name=\"t\">" + body + "</robot>"; }

std::string errorOf(const std::string& xml) {
  try {
    loadUrdfString(xml, {}, "test.urdf");
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

const char* kTwoLinks =
    "<link name=\"a\"/><link name=\"b\"/>"
    "<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>"
    "<axis xyz=\"0 0 2\"/><limit lower=\"-1\" upper=\"1\" velocity=\"3\" effort=\"1\"/></joint>";

}  // namespace

TEST(Model, DemoRobotHasThesisStructure) {
  const auto m = loadUrdfFile(capstack::test::demoUrdf());
  EXPECT_EQ(m.nq, 18);
  EXPECT_EQ(m.links[0].name, "base_link");
  for (const char* j : {"torso_1_joint", "torso_2_joint", "head_1_joint", "head_2_joint"}) EXPECT_GE(m.qIndex(j), 0) << j;
  for (const char* side : {"left", "right"}) {
    for (int i = 1; i <= 7; ++i) EXPECT_GE(m.qIndex(std::string("arm_") + side + "_" + std::to_string(i) + "_joint"), 0);
    EXPECT_GE(m.linkIndex(std::string("arm_") + side + "_tool_link"), 0);
  }
  for (int i = 0; i < m.nq; ++i) {
    EXPECT_LT(m.q_lower[i], m.q_upper[i]);
    EXPECT_TRUE(std::isfinite(m.v_max[i]));
  }
  // Topological order: every joint's parent link comes before its child.
  for (const auto& j : m.joints) EXPECT_LT(j.parent_link, j.child_link) << j.name;
}

TEST(Model, AxesAreNormalisedAndLimitsRead) {
  const auto m = loadUrdfString(robot(kTwoLinks));
  ASSERT_EQ(m.nq, 1);
  EXPECT_NEAR(m.joints[0].axis.norm(), 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(m.q_lower[0], -1.0);
  EXPECT_DOUBLE_EQ(m.q_upper[0], 1.0);
  EXPECT_DOUBLE_EQ(m.v_max[0], 3.0);
}

TEST(Model, ContinuousPrismaticFixedAndMimic) {
  const auto m = loadUrdfString(robot(
      "<link name=\"a\"/><link name=\"b\"/><link name=\"c\"/><link name=\"d\"/><link name=\"e\"/>"
      "<joint name=\"cont\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/></joint>"
      "<joint name=\"pri\" type=\"prismatic\"><parent link=\"b\"/><child link=\"c\"/><axis xyz=\"1 0 0\"/>"
      "<limit lower=\"0\" upper=\"0.5\" velocity=\"0.2\" effort=\"1\"/></joint>"
      "<joint name=\"fix\" type=\"fixed\"><parent link=\"c\"/><child link=\"d\"/></joint>"
      "<joint name=\"mim\" type=\"prismatic\"><parent link=\"d\"/><child link=\"e\"/><axis xyz=\"1 0 0\"/>"
      "<limit lower=\"0\" upper=\"0.5\" velocity=\"0.2\" effort=\"1\"/><mimic joint=\"pri\" multiplier=\"-2\" offset=\"0.1\"/></joint>"));
  EXPECT_EQ(m.nq, 2);
  EXPECT_TRUE(std::isinf(m.q_lower[m.qIndex("cont")]));
  EXPECT_TRUE(std::isinf(m.v_max[m.qIndex("cont")]));
  const auto& mim = m.joints[static_cast<std::size_t>(m.jointIndex("mim"))];
  EXPECT_TRUE(mim.is_mimic);
  EXPECT_EQ(mim.q_index, m.qIndex("pri"));
  EXPECT_DOUBLE_EQ(mim.multiplier, -2.0);
  EXPECT_DOUBLE_EQ(mim.offset, 0.1);
  EXPECT_EQ(m.qIndex("fix"), -1);
  EXPECT_EQ(m.support[static_cast<std::size_t>(m.linkIndex("e"))].size(), 3u);  // cont, pri, mim
}

TEST(Model, CapsuleGeometryIsKeptNotDropped) {
  const auto m = loadUrdfString(robot(
      "<link name=\"a\"><collision name=\"cap\"><origin xyz=\"0 0 0.1\"/><geometry><capsule radius=\"0.05\" length=\"0.3\"/></geometry></collision>"
      "<collision><geometry><sphere radius=\"0.2\"/></geometry></collision></link>"));
  ASSERT_EQ(m.links[0].collisions.size(), 2u);
  int capsules = 0;
  for (const auto& c : m.links[0].collisions)
    if (c.kind == CollisionGeometry::Kind::Capsule) {
      ++capsules;
      EXPECT_DOUBLE_EQ(c.radius, 0.05);
      EXPECT_DOUBLE_EQ(c.length, 0.3);
      EXPECT_DOUBLE_EQ(c.X_LG.translation().z(), 0.1);
      EXPECT_EQ(c.name, "cap");
    }
  EXPECT_EQ(capsules, 1);
}

TEST(Model, MeshUrisResolveThroughPackageMap) {
  const std::string xml = robot(
      "<link name=\"a\"><collision><geometry><mesh filename=\"package://pkg/meshes/a.stl\"/></geometry></collision>"
      "<collision><geometry><mesh filename=\"file:///abs/b.dae\"/></geometry></collision>"
      "<collision><geometry><mesh filename=\"package://unknown/c.stl\"/></geometry></collision></link>");
  const auto m = loadUrdfString(xml, {{"pkg", "/opt/pkg"}});
  ASSERT_EQ(m.links[0].collisions.size(), 3u);
  EXPECT_EQ(m.links[0].collisions[0].mesh_path, "/opt/pkg/meshes/a.stl");
  EXPECT_EQ(m.links[0].collisions[1].mesh_path, "/abs/b.dae");
  EXPECT_EQ(m.links[0].collisions[2].mesh_path, "");
  EXPECT_EQ(m.links[0].collisions[2].mesh_uri, "package://unknown/c.stl");
}

TEST(Model, BrokenInputNamesTheCulprit) {
  EXPECT_THAT(errorOf("<robot name=\"t\"><link name=\"a\"></robot>"), HasSubstr("test.urdf: malformed XML at line 1"));
  EXPECT_THAT(errorOf("<notrobot/>"), HasSubstr("no <robot>"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><joint name=\"j\" type=\"fixed\"><parent link=\"x\"/><child link=\"a\"/></joint>")),
              HasSubstr("joint 'j': parent link 'x' is not defined"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><joint name=\"j\" type=\"fixed\"><child link=\"a\"/></joint>")),
              HasSubstr("joint 'j': missing <parent"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"b\"/>"
                            "<joint name=\"j1\" type=\"fixed\"><parent link=\"a\"/><child link=\"b\"/></joint>"
                            "<joint name=\"j2\" type=\"fixed\"><parent link=\"b\"/><child link=\"a\"/></joint>")),
              HasSubstr("cycle"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>"
                            "<axis xyz=\"0 0 0\"/><limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/></joint>")),
              HasSubstr("joint 'j': zero axis"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>"
                            "<limit lower=\"1\" upper=\"-1\" velocity=\"1\" effort=\"1\"/></joint>")),
              HasSubstr("joint 'j': limit lower must not exceed upper"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"><collision><geometry><capsule radius=\"-1\" length=\"1\"/></geometry></collision></link>")),
              HasSubstr("link 'a': <capsule> needs radius > 0"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"a\"/>")), HasSubstr("link 'a' is defined twice"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"b\"/>")), HasSubstr("several root links"));
  EXPECT_THAT(errorOf(robot("<link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"floating\"><parent link=\"a\"/><child link=\"b\"/></joint>")),
              HasSubstr("unsupported joint type 'floating'"));
  EXPECT_THAT(errorOf(robot(std::string(kTwoLinks).replace(std::string(kTwoLinks).find("</joint>"), 8,
                                                            "<mimic joint=\"nope\"/></joint>"))),
              HasSubstr("mimics undefined joint 'nope'"));
  try {
    loadUrdfFile("/nonexistent/robot.urdf");
    FAIL() << "expected ModelError";
  } catch (const ModelError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/robot.urdf: cannot open file"));
  }
}

TEST(Model, PandaFromSharedLoads) {
  CAPSTACK_REQUIRE_SHARED(path, "models/panda_collision.urdf");
  const auto m = loadUrdfFile(path);
  EXPECT_GE(m.nq, 7);
  EXPECT_GE(m.linkIndex("panda_link7"), 0);
  int meshes_unresolved = 0;
  for (const auto& l : m.links)
    for (const auto& c : l.collisions) meshes_unresolved += c.kind == CollisionGeometry::Kind::Mesh && c.mesh_path.empty();
  EXPECT_EQ(meshes_unresolved, 0) << "the collision model has no meshes, only cylinders and spheres";
}

// ----- Locked joints ---------------------------------------------------------------------------

namespace {

// An arm (2 revolute joints) and a hand with `fingers` revolute finger joints, each finger's second
// phalanx a mimic of the first.
std::string handRobot(int fingers) {
  std::string s =
      "<link name=\"base\"/><link name=\"l1\"/><link name=\"hand\"/>"
      "<joint name=\"j1\" type=\"revolute\"><parent link=\"base\"/><child link=\"l1\"/><axis xyz=\"0 0 1\"/><limit lower=\"-2\" upper=\"2\" velocity=\"1\" effort=\"1\"/></joint>"
      "<joint name=\"j2\" type=\"revolute\"><parent link=\"l1\"/><child link=\"hand\"/><origin xyz=\"0 0 0.5\"/><axis xyz=\"0 1 0\"/><limit lower=\"-2\" upper=\"2\" velocity=\"1\" effort=\"1\"/></joint>";
  for (int f = 0; f < fingers; ++f) {
    const std::string n = std::to_string(f);
    s += "<link name=\"f" + n + "a\"/><link name=\"f" + n + "b\"/>"
         "<joint name=\"f" + n + "\" type=\"revolute\"><parent link=\"hand\"/><child link=\"f" + n + "a\"/><origin xyz=\"0.01 " + n +
         "e-3 0.1\" rpy=\"0.1 0 0\"/><axis xyz=\"1 0 0\"/><limit lower=\"0\" upper=\"1.5\" velocity=\"1\" effort=\"1\"/></joint>"
         "<joint name=\"f" + n + "m\" type=\"prismatic\"><parent link=\"f" + n + "a\"/><child link=\"f" + n + "b\"/><origin xyz=\"0 0 0.03\"/>"
         "<axis xyz=\"0 0 1\"/><limit lower=\"0\" upper=\"0.1\" velocity=\"1\" effort=\"1\"/><mimic joint=\"f" + n + "\" multiplier=\"0.05\" offset=\"0.001\"/></joint>";
  }
  return robot(s);
}

}  // namespace

TEST(Model, LockedJointsLeaveQAndKeepTheKinematics) {
  const auto full = loadUrdfString(handRobot(40));
  auto locked = full;
  std::map<std::string, double> values;
  for (int f = 0; f < 40; ++f) values["f" + std::to_string(f)] = 0.02 * f;
  capstack::model::lockJoints(locked, values);
  const auto bare = loadUrdfString(handRobot(0));
  EXPECT_EQ(full.nq, 42);
  EXPECT_EQ(locked.nq, bare.nq);  // the tick sees the robot without fingers
  EXPECT_EQ(locked.q_names, bare.q_names);
  for (std::size_t li = 0; li < locked.links.size(); ++li) EXPECT_LE(locked.support[li].size(), 2u) << locked.links[li].name;
  // FK of every link equals the full model's with the fingers at their lock values.
  capstack::kinematics::KinematicsData kf(full), kl(locked);
  Eigen::VectorXd qf = Eigen::VectorXd::Zero(full.nq), ql(2);
  ql << 0.3, -0.7;
  qf[full.qIndex("j1")] = 0.3;
  qf[full.qIndex("j2")] = -0.7;
  for (const auto& [j, v] : values) qf[full.qIndex(j)] = v;
  capstack::kinematics::forwardKinematics(full, kf, qf);
  capstack::kinematics::forwardKinematics(locked, kl, ql);
  for (std::size_t li = 0; li < full.links.size(); ++li)
    EXPECT_TRUE(kf.X_WL[li].isApprox(kl.X_WL[li], 1e-12)) << full.links[li].name;
}

TEST(Model, LockedJointErrorsNameTheJoint) {
  auto m = loadUrdfString(handRobot(1), {}, "hand.urdf");
  auto err = [&](const std::map<std::string, double>& v) {
    try {
      auto copy = m;
      capstack::model::lockJoints(copy, v);
    } catch (const ModelError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_EQ(err({{"nope", 0.0}}), "hand.urdf: locked joint 'nope' is not in the model");
  EXPECT_THAT(err({{"f0m", 0.0}}), HasSubstr("'f0m' is a mimic joint"));
  EXPECT_THAT(err({{"f0", 2.0}}), HasSubstr("'f0': value 2.000000 outside its limits"));
}

TEST(Model, ScenarioLocksJointsByNameOrActiveSubset) {
  const fs::path dir = fs::temp_directory_path() / "capstack_model_test_locked";
  fs::create_directories(dir);
  const std::string urdf = capstack::test::demoUrdf(), caps = capstack::test::sourcePath("models/reemh/capsules.json");
  auto load = [&](const std::string& robot_extra, const std::string& rest = "") {
    std::ofstream(dir / "s.json") << "{\"robot\": {\"urdf\": \"" << urdf << "\", \"capsules\": \"" << caps << "\"" << robot_extra << "}" << rest << "}";
    return capstack::scenario::loadScenario((dir / "s.json").string());
  };
  EXPECT_EQ(load(", \"locked_joints\": {\"head_1_joint\": 0.1, \"head_2_joint\": 0}").model.nq, 16);
  const auto s = load(", \"active_joints\": [\"arm_left_1_joint\", \"arm_left_2_joint\"]", ", \"home\": {\"arm_left_4_joint\": 1.2}");
  EXPECT_EQ(s.model.nq, 2);
  EXPECT_EQ(s.home.size(), 2);
  auto error = [&](const std::string& extra) {
    try {
      load(extra);
    } catch (const ModelError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_THAT(error(", \"locked_joints\": {\"nope\": 0}"), HasSubstr("s.json: robot.locked_joints: "));
  EXPECT_THAT(error(", \"locked_joints\": {\"nope\": 0}"), HasSubstr("locked joint 'nope' is not in the model"));
  EXPECT_THAT(error(", \"active_joints\": [\"nope\"]"), HasSubstr("robot.active_joints: '\"nope\"' is not a joint of the model"));
  fs::remove_all(dir);
}
