// Robot model loading: the demo robot, the Panda, joint kinds and every broken-input error.
#include "capstack/model/robot_model.hpp"
#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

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
