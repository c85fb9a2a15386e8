// Bringing your own robot (docs/robots.md): chain tips, the skeleton mapped onto two arms, SRDF
// group states and end effectors, a scenario written from a URDF (capstack-init, capstack-server
// --urdf) on the bundled robot and on the shipped Panda and UR5 (../shared), configuration errors
// naming the file and the field, and FK of the generated scenario's model against KDL.
#include "kdl_reference.hpp"
#include "test_paths.hpp"

#include "capstack/collision/srdf.hpp"
#include "capstack/kinematics/kinematics.hpp"
#include "capstack/scenario/robot_init.hpp"
#include "capstack/scenario/scenario.hpp"

#include <gtest/gtest.h>
#include <kdl/chainfksolverpos_recursive.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <random>

using namespace capstack;
using nlohmann::json;

namespace {

std::vector<std::string> tipNames(const model::RobotModel& m) {
  std::vector<std::string> out;
  for (const auto& t : scenario::detectChainTips(m)) out.push_back(t.link);
  return out;
}

std::string errorOf(const json& doc, const std::string& path) {
  try {
    scenario::parseScenario(doc, path);
  } catch (const model::ModelError& e) {
    return e.what();
  }
  return "";
}

// A base with two 3-joint arms, each ending in a hand with two fingers (one a mimic), a tool link
// on one hand, and two wheels on the base.
const char* kToyRobot = R"(<robot name="toy">
  <link name="base"/><link name="torso"/>
  <joint name="torso_joint" type="revolute"><parent link="base"/><child link="torso"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="wheel_l"/><link name="wheel_r"/>
  <joint name="wheel_l_joint" type="continuous"><parent link="base"/><child link="wheel_l"/><origin xyz="0 0.3 0"/><axis xyz="0 1 0"/></joint>
  <joint name="wheel_r_joint" type="continuous"><parent link="base"/><child link="wheel_r"/><origin xyz="0 -0.3 0"/><axis xyz="0 1 0"/></joint>
  ARM_l ARM_r
</robot>)";

std::string toyRobot() {
  std::string arm_template = R"(
  <link name="S_1"/><link name="S_2"/><link name="S_3"/><link name="S_hand"/><link name="S_f1"/><link name="S_f2"/>
  <joint name="S_1_joint" type="revolute"><parent link="torso"/><child link="S_1"/><origin xyz="0 Y 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="S_2_joint" type="revolute"><parent link="S_1"/><child link="S_2"/><origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="S_3_joint" type="revolute"><parent link="S_2"/><child link="S_3"/><origin xyz="0 0 -0.3"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <joint name="S_hand_joint" type="fixed"><parent link="S_3"/><child link="S_hand"/><origin xyz="0 0 -0.1"/></joint>
  <joint name="S_f1_joint" type="prismatic"><parent link="S_hand"/><child link="S_f1"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" velocity="1" effort="1"/></joint>
  <joint name="S_f2_joint" type="prismatic"><parent link="S_hand"/><child link="S_f2"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" velocity="1" effort="1"/><mimic joint="S_f1_joint"/></joint>)";
  std::string text = kToyRobot;
  for (const auto& [key, side, y] : {std::tuple{"ARM_l", "l", "0.2"}, std::tuple{"ARM_r", "r", "-0.2"}}) {
    std::string arm = arm_template;
    for (std::size_t at; (at = arm.find("S_")) != std::string::npos;) arm.replace(at, 2, std::string(side) + "~");
    for (std::size_t at; (at = arm.find('~')) != std::string::npos;) arm.replace(at, 1, "_");
    arm.replace(arm.find(" Y "), 3, std::string(" ") + y + " ");
    text.replace(text.find(key), 5, arm);
  }
  return text;
}

}  // namespace

TEST(ChainTips, FingersCollapseOntoTheHandAndWheelsAreDropped) {
  const model::RobotModel m = model::loadUrdfString(toyRobot());
  EXPECT_EQ(tipNames(m), (std::vector<std::string>{"l_hand", "r_hand"}));
  for (const auto& t : scenario::detectChainTips(m)) EXPECT_EQ(t.joints, 4) << t.link;  // torso + 3
}

TEST(ChainTips, BundledRobotTipsAndSkeletonMapping) {
  const model::RobotModel m = model::loadUrdfFile(test::demoUrdf());
  const auto tips = tipNames(m);
  ASSERT_EQ(tips.size(), 2u) << ::testing::PrintToString(tips);
  // The mapping onto the detected chains finds the bundled robot's own skeleton links.
  const auto mapped = scenario::mapSkeletonOntoChains(m, tips, m.neutralConfiguration());
  ASSERT_TRUE(mapped.links) << mapped.reason;
  const retargeting::RetargetConfig defaults;
  EXPECT_EQ(mapped.links->torso_link, defaults.torso_link);
  EXPECT_EQ(mapped.links->left.shoulder, defaults.left.shoulder);
  EXPECT_EQ(mapped.links->left.elbow, defaults.left.elbow);
  EXPECT_EQ(mapped.links->left.wrist, defaults.left.wrist);
  EXPECT_EQ(mapped.links->right.shoulder, defaults.right.shoulder);
  EXPECT_EQ(mapped.links->right.wrist, defaults.right.wrist);
}

TEST(ChainTips, ToySkeletonMapsLeftAndRight) {
  const model::RobotModel m = model::loadUrdfString(toyRobot());
  const auto mapped = scenario::mapSkeletonOntoChains(m, tipNames(m), m.neutralConfiguration());
  ASSERT_TRUE(mapped.links) << mapped.reason;
  EXPECT_EQ(mapped.links->torso_link, "torso");
  EXPECT_EQ(mapped.links->left.shoulder, "l_1");
  EXPECT_EQ(mapped.links->left.elbow, "l_2");
  EXPECT_EQ(mapped.links->left.wrist, "l_3");
  EXPECT_EQ(mapped.right_tip, "r_hand");
}

TEST(Srdf, GroupStatesAndEndEffectors) {
  const auto s = collision::parseSrdfSemantics(R"(<robot name="r">
    <group_state name="ready" group="arm"><joint name="j1" value="0.5"/><joint name="base" value="0 0 0"/></group_state>
    <group_state name="up" group="arm"><joint name="j1" value="-1e-1"/></group_state>
    <end_effector name="hand" parent_link="tool" group="hand"/><end_effector name="hand2" parent_link="tool" group="h"/>
  </robot>)");
  ASSERT_EQ(s.group_states.size(), 2u);
  EXPECT_EQ(s.group_states[0].name, "ready");
  EXPECT_EQ(s.group_states[0].joints.size(), 1u);  // the multi-DOF value is skipped
  EXPECT_DOUBLE_EQ(s.group_states[1].joints.at("j1"), -0.1);
  EXPECT_EQ(s.end_effector_links, (std::vector<std::string>{"tool"}));
  try {
    collision::parseSrdfSemantics(R"(<robot><group_state name="x"><joint name="j" value="abc"/></group_state></robot>)", "r.srdf");
    FAIL() << "no error";
  } catch (const model::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("r.srdf: <group_state> at line 1: joint 'j': value 'abc' is not a number"), std::string::npos)
        << e.what();
  }
}

TEST(ScenarioErrors, NameTheFileAndTheField) {
  const std::string scenario = test::sourcePath("models/reemh/scenario.json");
  std::ifstream in(scenario);
  const json doc = json::parse(in);
  json bad = doc;
  bad["skeleton"]["links"] = {{"torso", "torso_9_link"}};
  EXPECT_EQ(errorOf(bad, scenario), scenario + ": skeleton.links.torso: unknown link 'torso_9_link'");
  bad = doc;
  bad["skeleton"]["links"] = {{"left", {{"wrist", "nowhere"}}}};
  EXPECT_EQ(errorOf(bad, scenario), scenario + ": skeleton.links.left.wrist: unknown link 'nowhere'");
  bad = doc;
  bad["robot"].erase("urdf");
  EXPECT_EQ(errorOf(bad, scenario), scenario + ": robot.urdf: missing (the robot's URDF file)");
  bad = doc;
  bad["robot"]["urdf"] = "nope.urdf";
  EXPECT_NE(errorOf(bad, scenario).find(scenario + ": robot.urdf: "), std::string::npos) << errorOf(bad, scenario);
  bad = doc;
  bad["robot"]["generate_pairs"] = {{"sample", 3}};
  EXPECT_EQ(errorOf(bad, scenario), scenario + ": robot.generate_pairs.sample: unknown field (samples)");
  bad = doc;
  bad["robot"]["package_path"] = {"/nonexistent/dir"};
  EXPECT_EQ(errorOf(bad, scenario), scenario + ": robot.package_path: '/nonexistent/dir' is not a directory");
}

TEST(ScenarioSkeleton, OptionalSectionIsDisabledOnAOneArmRobot) {
  const std::string dir = testing::TempDir() + "capstack_robots_toy";
  std::filesystem::create_directories(dir);
  const std::string urdf = dir + "/one_arm.urdf";
  {
    // The toy robot with one arm: no skeleton mapping.
    std::string text = toyRobot();
    const std::size_t r = text.find("<link name=\"r_1\"/>");
    text = text.substr(0, r) + "</robot>";
    std::ofstream(urdf) << text;
  }
  const json doc = {{"robot", {{"urdf", urdf}}}, {"stack", json::array({json::array({{{"name", "limits"}, {"type", "joint_limits"}}})})}};
  const scenario::Scenario s = scenario::parseScenario(doc, dir + "/s.json");
  EXPECT_FALSE(s.skeleton.enabled);
  EXPECT_NE(s.skeleton.disabled_reason.find("1 chain tip(s)"), std::string::npos) << s.skeleton.disabled_reason;
  const bool noted = std::any_of(s.notes.begin(), s.notes.end(), [](const std::string& n) { return n.starts_with("skeleton: disabled"); });
  EXPECT_TRUE(noted);
  // The two-arm toy: mapped, with a note.
  std::ofstream(urdf) << toyRobot();
  const scenario::Scenario two = scenario::parseScenario(doc, dir + "/s.json");
  EXPECT_TRUE(two.skeleton.enabled);
  EXPECT_EQ(two.skeleton.retarget.torso_link, "torso");
  // "skeleton": false disables it explicitly.
  json off = doc;
  off["skeleton"] = false;
  EXPECT_FALSE(scenario::parseScenario(off, dir + "/s.json").skeleton.enabled);
}

TEST(RobotInit, BundledRobotScenarioLoadsAndBuilds) {
  scenario::InitOptions o;
  o.srdf = test::sourcePath("models/reemh/reemh.srdf");
  o.capsules = test::sourcePath("models/reemh/capsules.json");
  const auto made = scenario::initScenario(test::demoUrdf(), o);
  EXPECT_EQ(made.tips_from, "detected");
  ASSERT_EQ(made.tips.size(), 2u);
  const scenario::Scenario s = scenario::parseScenario(made.scenario, test::sourcePath("models/reemh/generated.json"));
  EXPECT_TRUE(s.skeleton.enabled);
  EXPECT_EQ(s.skeleton.yield.size(), 2u);
  auto c = scenario::buildController(s);
  EXPECT_NE(c->stack().find("skeleton"), nullptr);
  EXPECT_NE(c->stack().find(made.tips[0]), nullptr);
  EXPECT_NE(c->stack().find("posture"), nullptr);
  EXPECT_GT(c->collisions().selfPairCount(), 0);
}

namespace {

void expectFkEqualsKdl(const model::RobotModel& m, const std::string& urdf, const std::string& tip) {
  const KDL::Chain chain = test::kdlChain(urdf, m.links[0].name, tip);
  KDL::ChainFkSolverPos_recursive fk(chain);
  const int link = m.requireLink(tip);
  std::vector<int> q_of_chain;
  for (const int ji : m.support[static_cast<std::size_t>(link)]) q_of_chain.push_back(m.joints[static_cast<std::size_t>(ji)].q_index);
  ASSERT_EQ(q_of_chain.size(), chain.getNrOfJoints());
  std::mt19937 rng(5);
  kinematics::KinematicsData data(m);
  for (int t = 0; t < 100; ++t) {
    Eigen::VectorXd q(m.nq);
    for (int i = 0; i < m.nq; ++i) {
      const double lo = std::isfinite(m.q_lower[i]) ? m.q_lower[i] : -M_PI, hi = std::isfinite(m.q_upper[i]) ? m.q_upper[i] : M_PI;
      q[i] = std::uniform_real_distribution<double>(lo, hi)(rng);
    }
    kinematics::forwardKinematics(m, data, q);
    KDL::JntArray kq(chain.getNrOfJoints());
    for (unsigned i = 0; i < chain.getNrOfJoints(); ++i) kq(i) = q[q_of_chain[i]];
    KDL::Frame F;
    ASSERT_GE(fk.JntToCart(kq, F), 0);
    const Eigen::Isometry3d& X = data.X_WL[static_cast<std::size_t>(link)];
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(X.translation()[r], F.p(r), 1e-12) << tip;
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(X.linear()(r, c), F.M(r, c), 1e-12) << tip;
    }
  }
}

}  // namespace

TEST(RobotInitShared, PandaScenarioFromUrdfAndSrdf) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  const std::string urdf = erd + "/robots/panda_description/urdf/panda.urdf";
  scenario::InitOptions o;
  o.package_path = {erd};  // ROS_PACKAGE_PATH-style: the folder is the package example-robot-data
  o.srdf = erd + "/robots/panda_description/srdf/panda.srdf";
  const auto made = scenario::initScenario(urdf, o);
  EXPECT_EQ(made.tips, (std::vector<std::string>{"panda_hand_tcp"}));
  EXPECT_EQ(made.tips_from, "SRDF end_effector");
  EXPECT_EQ(made.home_from, "SRDF group_state 'default'");
  EXPECT_NEAR(made.scenario["home"]["panda_joint4"].get<double>(), -2.35619, 1e-9);
  const scenario::Scenario s = scenario::parseScenario(made.scenario, erd + "/panda.scenario.json");
  EXPECT_FALSE(s.skeleton.enabled);
  for (const auto& n : s.notes) EXPECT_FALSE(n.starts_with("warning: ")) << n;  // nothing inside d_s at the SRDF's home
  auto c = scenario::buildController(s);
  EXPECT_NE(c->stack().find("panda_hand_tcp"), nullptr);
  expectFkEqualsKdl(s.model, urdf, "panda_hand_tcp");

  // Without the SRDF: the tip is detected (the fingers collapse onto the hand), pairs generated.
  o.srdf.clear();
  const auto bare = scenario::initScenario(urdf, o);
  EXPECT_EQ(bare.tips, (std::vector<std::string>{"panda_hand"}));
  EXPECT_EQ(bare.scenario["robot"]["generate_pairs"], true);
  json quick = bare.scenario;
  quick["robot"]["generate_pairs"] = {{"samples", 500}};
  const scenario::Scenario g = scenario::parseScenario(quick, erd + "/panda.scenario.json");
  EXPECT_GT(g.collision.disabled.size(), 10u);
}

TEST(RobotInitShared, Ur5ScenarioFromUrdf) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  const std::string urdf = erd + "/robots/ur_description/urdf/ur5_robot.urdf";
  scenario::InitOptions o;
  o.packages = {{"example-robot-data", erd}};
  o.srdf = erd + "/robots/ur_description/srdf/ur5.srdf";
  const auto made = scenario::initScenario(urdf, o);
  // ee_link and tool0 hang off wrist_3_link on the same joints: their common link.
  EXPECT_EQ(made.tips, (std::vector<std::string>{"wrist_3_link"}));
  EXPECT_EQ(made.home_from, "neutral (0 clamped into the limits)");
  const scenario::Scenario s = scenario::parseScenario(made.scenario, erd + "/ur5.scenario.json");
  auto c = scenario::buildController(s);
  EXPECT_EQ(s.model.nq, 6);
  expectFkEqualsKdl(s.model, urdf, "wrist_3_link");
  expectFkEqualsKdl(s.model, urdf, "tool0");
}
