// Disabled pairs generated MoveIt-style on fitted capsules, against the shipped panda.srdf, and the
// load-time warning for pairs inside d_s at home.
#include "capstack/collision/link_capsules.hpp"
#include "capstack/collision/pair_generation.hpp"
#include "capstack/collision/srdf.hpp"
#include "capstack/model/robot_model.hpp"
#include "capstack/scenario/scenario.hpp"
#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>

namespace fs = std::filesystem;
using ::testing::HasSubstr;

namespace {

std::set<std::pair<std::string, std::string>> keyed(const std::vector<capstack::collision::LinkPair>& pairs) {
  std::set<std::pair<std::string, std::string>> s;
  for (const auto& p : pairs) s.insert({std::min(p.link1, p.link2), std::max(p.link1, p.link2)});
  return s;
}

// One cache for the Panda tests of this file (each fits the meshes once at most).
fs::path sharedCache() { return fs::temp_directory_path() / "capstack_pair_generation_test_cache"; }

}  // namespace

TEST(PairGeneration, TwoLinkArmAdjacentDefaultAndNever) {
  // base - j1 - a - j2 - b - j3 - c; c's capsule overlaps a's at q = 0, b never reaches... base.
  const auto m = capstack::model::loadUrdfString(
      "<robot name=\"t\"><link name=\"base\"/><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/>"
      "<joint name=\"j1\" type=\"revolute\"><parent link=\"base\"/><child link=\"a\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/></joint>"
      "<joint name=\"j2\" type=\"prismatic\"><parent link=\"a\"/><child link=\"b\"/><origin xyz=\"0 0 1\"/><axis xyz=\"0 0 1\"/><limit lower=\"0\" upper=\"0.1\" velocity=\"1\" effort=\"1\"/></joint>"
      "<joint name=\"j3\" type=\"revolute\"><parent link=\"b\"/><child link=\"c\"/><origin xyz=\"0 0 1\"/><axis xyz=\"0 1 0\"/><limit lower=\"-0.1\" upper=\"0.1\" velocity=\"1\" effort=\"1\"/></joint>"
      "</robot>");
  std::vector<capstack::collision::LinkCapsule> caps{
      {"base", 0, {0, 0, -0.5}, {0, 0, -0.2}, 0.05},
      {"a", m.linkIndex("a"), {0, 0, 0}, {0, 0, 0.8}, 0.05},
      {"b", m.linkIndex("b"), {0, 0, 0}, {0, 0, 0.8}, 0.05},
      {"c", m.linkIndex("c"), {0, 0, -1.9}, {0, 0, -1.5}, 0.05}};  // reaches down into a
  const auto pairs = capstack::collision::generateDisabledPairs(m, caps, m.neutralConfiguration(), {200, 0.95, 0.03, 1});
  std::map<std::pair<std::string, std::string>, std::string> reason;
  for (const auto& p : pairs) reason[{std::min(p.link1, p.link2), std::max(p.link1, p.link2)}] = p.reason;
  auto reasonOf = [&](const std::string& x, const std::string& y) { return reason[{x, y}]; };
  EXPECT_EQ(reasonOf("a", "base"), "Adjacent");
  EXPECT_EQ(reasonOf("a", "b"), "Adjacent");
  EXPECT_EQ(reasonOf("b", "c"), "Adjacent");
  EXPECT_EQ(reasonOf("a", "c"), "Default");
  EXPECT_EQ(reasonOf("b", "base"), "Never");
  EXPECT_TRUE(capstack::collision::pairsInsideAtHome(m, caps, pairs, m.neutralConfiguration(), 0.03).empty());
  const auto inside = capstack::collision::pairsInsideAtHome(m, caps, {}, m.neutralConfiguration(), 0.03);
  ASSERT_EQ(inside.size(), 1u);
  EXPECT_EQ(inside[0].name, "a|c");
  const auto parsed = capstack::collision::parseSrdfDisabledPairs(capstack::collision::srdfWithDisabledPairs("t", pairs));
  EXPECT_EQ(keyed(parsed), keyed(pairs));
}

TEST(PairGeneration, PandaAgainstTheShippedSrdf) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  const auto m = capstack::model::loadUrdfFile(erd + "/robots/panda_description/urdf/panda.urdf", {{"example-robot-data", erd}});
  const fs::path cache = sharedCache();
  capstack::collision::DeriveOptions options;
  options.cache_dir = cache.string();
  const auto caps = capstack::collision::capsulesFromCollisionGeometry(m, options).capsules;
  const Eigen::VectorXd home = m.neutralConfiguration();
  const auto generated = capstack::collision::generateDisabledPairs(m, caps, home, {2000, 0.95, 0.03, 1});
  const auto shipped = capstack::collision::loadSrdfDisabledPairs(erd + "/robots/panda_description/srdf/panda.srdf");
  const auto g = keyed(generated), s = keyed(shipped);
  int both = 0;
  for (const auto& p : g) both += static_cast<int>(s.count(p));
  const double precision = static_cast<double>(both) / static_cast<double>(g.size());
  const double recall = static_cast<double>(both) / static_cast<double>(s.size());
  std::printf("  generated %zu, shipped %zu, common %d: precision %.2f recall %.2f\n", g.size(), s.size(), both, precision, recall);
  EXPECT_GE(precision, 0.7);
  EXPECT_GE(recall, 0.7);
  EXPECT_TRUE(capstack::collision::pairsInsideAtHome(m, caps, generated, home, 0.03).empty());
}

TEST(PairGeneration, ScenarioWarnsAboutPairsInsideDsAtHomeByName) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  const fs::path dir = fs::temp_directory_path() / "capstack_pair_generation_scenario";
  fs::create_directories(dir);
  ::setenv("CAPSTACK_CACHE_DIR", sharedCache().c_str(), 1);
  std::ofstream(dir / "scenario.json") << "{\"robot\": {\"urdf\": \"" << erd << "/robots/panda_description/urdf/panda.urdf\", "
                                       << "\"packages\": {\"example-robot-data\": \"" << erd << "\"}}}";
  const auto s = capstack::scenario::loadScenario((dir / "scenario.json").string());
  ::unsetenv("CAPSTACK_CACHE_DIR");
  EXPECT_EQ(s.collision.capsules.size(), 17u);  // 9 meshes fitted + the fingers' boxes
  bool warned = false;
  for (const auto& n : s.notes) warned = warned || (n.find("warning: self-collision pair '") == 0 && n.find("inside d_s 0.030 m") != std::string::npos);
  EXPECT_TRUE(warned) << "no SRDF: the Panda's hand and fingers touch link 5 and 7 at q = 0";
  EXPECT_TRUE(fs::exists(sharedCache() / "mesh-capsules"));
  fs::remove_all(dir);
  fs::remove_all(sharedCache());
}

TEST(PairGeneration, DemoScenarioHasNoPairInsideDsAtHome) {
  const auto s = capstack::scenario::loadScenario(capstack::test::sourcePath("models/reemh/scenario.json"));
  for (const auto& n : s.notes) EXPECT_THAT(n, ::testing::Not(HasSubstr("warning:")));
}
