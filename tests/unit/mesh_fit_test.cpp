// Mesh files (STL, COLLADA, OBJ through assimp), convex hulls, covering capsules fitted to meshes,
// their cache, and the shipped Panda and UR5 (../shared) with 0 vertices outside their capsules.
#include "capstack/collision/link_capsules.hpp"
#include "capstack/fitting/capsule_cache.hpp"
#include "capstack/fitting/mesh_capsule_fit.hpp"
#include "capstack/geometry/capsule_fit.hpp"
#include "capstack/mesh/triangle_mesh.hpp"
#include "capstack/model/robot_model.hpp"
#include "test_paths.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <random>

namespace fs = std::filesystem;
using capstack::fitting::capsuleSignedDistance;
using capstack::geometry::CapsuleSegment;
using capstack::model::ModelError;
using ::testing::HasSubstr;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("capstack_mesh_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path / name) << text;
    return (path / name).string();
  }
};

std::string errorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const ModelError& e) {
    return e.what();
  }
  return "";
}

double volume(const CapsuleSegment& c) { return capstack::geometry::capsule_volume(c.radius, (c.p1 - c.p0).norm()); }

// A unit cube as OBJ with two vertices no face uses, far away.
const char* kCubeObj = R"(v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 0 0 1
v 1 0 1
v 1 1 1
v 0 1 1
v 50 50 50
v -50 0 0
f 1 3 2
f 1 4 3
f 5 6 7
f 5 7 8
f 1 2 6
f 1 6 5
f 2 3 7
f 2 7 6
f 3 4 8
f 3 8 7
f 4 1 5
f 4 5 8
)";

// A COLLADA triangle in millimetres under a translated node, plus a vertex no triangle uses.
const char* kTriangleDae = R"(<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Y_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tri" name="tri"><mesh>
      <source id="tri-pos"><float_array id="tri-pos-array" count="12">0 0 0 100 0 0 0 200 0 9000 9000 9000</float_array>
        <technique_common><accessor source="#tri-pos-array" count="4" stride="3">
          <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
      <vertices id="tri-vtx"><input semantic="POSITION" source="#tri-pos"/></vertices>
      <triangles count="1"><input semantic="VERTEX" source="#tri-vtx" offset="0"/><p>0 1 2</p></triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene"><node id="n" name="n"><translate>0 0 50</translate>
      <instance_geometry url="#tri"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
)";

}  // namespace

TEST(Mesh, ObjKeepsOnlyVerticesFacesUseAndAppliesScale) {
  TempDir dir;
  const auto m = capstack::mesh::loadMesh(dir.write("cube.obj", kCubeObj), Eigen::Vector3d(2.0, 1.0, 0.5));
  EXPECT_EQ(m.vertices.size(), 8u);
  EXPECT_EQ(m.triangles.size(), 12u);
  Eigen::Vector3d hi = Eigen::Vector3d::Constant(-1e9);
  for (const auto& v : m.vertices) hi = hi.cwiseMax(v);
  EXPECT_TRUE(hi.isApprox(Eigen::Vector3d(2.0, 1.0, 0.5), 1e-12)) << hi.transpose();
}

TEST(Mesh, ColladaAppliesUnitAndNodeTransformKeepsUpAxisAndDropsUnusedVertices) {
  TempDir dir;
  const auto m = capstack::mesh::loadMesh(dir.write("tri.dae", kTriangleDae));
  ASSERT_EQ(m.vertices.size(), 3u);
  ASSERT_EQ(m.triangles.size(), 1u);
  std::vector<Eigen::Vector3d> expected{{0, 0, 0.05}, {0.1, 0, 0.05}, {0, 0.2, 0.05}};
  for (const auto& e : expected) {
    double best = 1e9;
    for (const auto& v : m.vertices) best = std::min(best, (v - e).norm());
    EXPECT_LT(best, 1e-7) << e.transpose();  // assimp stores floats
  }
}

TEST(Mesh, AsciiStlLoads) {
  TempDir dir;
  const std::string stl =
      "solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n"
      "facet normal 0 0 1\nouter loop\nvertex 1 0 0\nvertex 1 1 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid t\n";
  const auto m = capstack::mesh::loadMesh(dir.write("sq.stl", stl));
  EXPECT_EQ(m.vertices.size(), 4u);  // shared corners joined
  EXPECT_EQ(m.triangles.size(), 2u);
}

TEST(Mesh, MissingAndBrokenFilesNameTheFile) {
  TempDir dir;
  const std::string missing = (dir.path / "nope.stl").string();
  EXPECT_THAT(errorOf([&] { capstack::mesh::loadMesh(missing); }), HasSubstr(missing + ": mesh file not found"));
  const std::string broken = dir.write("broken.dae", "<COLLADA><not closed");
  EXPECT_THAT(errorOf([&] { capstack::mesh::loadMesh(broken); }), HasSubstr(broken + ": cannot read mesh"));
  const std::string empty = dir.write("empty.obj", "v 0 0 0\nv 1 0 0\n");
  EXPECT_THAT(errorOf([&] { capstack::mesh::loadMesh(empty); }), HasSubstr(empty + ":"));
}

TEST(ConvexHull, CubeWithInteriorPoints) {
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 8; ++i) pts.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.01, 0.99);
  for (int i = 0; i < 300; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  const auto h = capstack::mesh::convexHull(pts);
  EXPECT_NEAR(h.volume, 1.0, 1e-6);  // points joggled by 1e-7 of the size
  EXPECT_EQ(h.vertices.size(), 8u);
  EXPECT_EQ(h.triangles.size(), 12u);
}

TEST(ConvexHull, SphereSamplesApproachTheBallVolume) {
  std::vector<Eigen::Vector3d> pts;
  std::mt19937 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  for (int i = 0; i < 3000; ++i) pts.push_back(Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized());
  const auto h = capstack::mesh::convexHull(pts);
  EXPECT_GT(h.volume, 0.97 * 4.0 / 3.0 * std::numbers::pi);
  EXPECT_LT(h.volume, 4.0 / 3.0 * std::numbers::pi);
  EXPECT_EQ(h.vertices.size(), pts.size());
}

TEST(ConvexHull, DegenerateSetsHaveZeroVolume) {
  EXPECT_EQ(capstack::mesh::convexHull({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}}).volume, 0.0);
  EXPECT_EQ(capstack::mesh::convexHull({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}}).volume, 0.0);
}

TEST(CoveringCapsule, CylinderPointsMatchTheAnalyticMinimumAndAreCovered) {
  // A tilted, offset cylinder (r 0.05, length 0.3) sampled on its rims and mantle.
  const Eigen::Isometry3d X = Eigen::Translation3d(0.1, -0.2, 0.3) * Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized());
  std::vector<Eigen::Vector3d> pts;
  for (int i = 0; i < 64; ++i)
    for (double z : {-0.15, -0.05, 0.05, 0.15}) {
      const double a = 2.0 * std::numbers::pi * i / 64.0;
      pts.push_back(X * Eigen::Vector3d(0.05 * std::cos(a), 0.05 * std::sin(a), z));
    }
  const CapsuleSegment c = capstack::fitting::coveringCapsule(pts);
  for (const auto& p : pts) EXPECT_LE(capsuleSignedDistance(c, p), 0.0);
  const CapsuleSegment ref = capstack::geometry::fit_capsule(capstack::geometry::Cylinder{0.05, 0.3}, X);
  EXPECT_LT(volume(c), 1.01 * volume(ref)) << volume(c) << " vs analytic " << volume(ref);
  EXPECT_NEAR(std::abs((c.p1 - c.p0).normalized().dot(X.linear().col(2))), 1.0, 1e-3);
}

TEST(MeshFit, LShapeSplitsIntoTwoCapsulesAndEveryVertexIsCovered) {
  // Two boxes 0.4 x 0.06 x 0.06 at right angles: one capsule would swallow the whole square.
  capstack::mesh::TriangleMesh m;
  auto box = [&](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
    const int base = static_cast<int>(m.vertices.size());
    for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
    const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4}, {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
    for (const auto& t : f) m.triangles.push_back({base + t[0], base + t[1], base + t[2]});
  };
  box({0, 0, 0}, {0.4, 0.06, 0.06});
  box({0, 0.06, 0}, {0.06, 0.4, 0.06});
  const auto one = capstack::fitting::fitMesh(m, {1, 1.6, 0.15});
  const auto fit = capstack::fitting::fitMesh(m, {3, 1.6, 0.15});
  ASSERT_EQ(one.capsules.size(), 1u);
  EXPECT_GE(fit.capsules.size(), 2u);
  EXPECT_LT(fit.capsule_volume, 0.6 * one.capsule_volume);
  for (const auto& v : m.vertices) {
    double d = 1e9;
    for (const auto& c : fit.capsules) d = std::min(d, capsuleSignedDistance(c, v));
    EXPECT_LE(d, 0.0) << v.transpose();
  }
}

TEST(MeshFit, CacheReturnsTheSameCapsulesAndFollowsTheContent) {
  TempDir dir;
  const std::string obj = dir.write("cube.obj", kCubeObj);
  const std::string cache = (dir.path / "cache").string();
  const auto first = capstack::fitting::fitMeshFile(obj, Eigen::Vector3d::Ones(), {}, cache);
  const auto second = capstack::fitting::fitMeshFile(obj, Eigen::Vector3d::Ones(), {}, cache);
  EXPECT_FALSE(first.from_cache);
  ASSERT_TRUE(second.from_cache);
  ASSERT_EQ(first.fit.capsules.size(), second.fit.capsules.size());
  for (std::size_t i = 0; i < first.fit.capsules.size(); ++i) {
    EXPECT_EQ(first.fit.capsules[i].p0, second.fit.capsules[i].p0);
    EXPECT_EQ(first.fit.capsules[i].radius, second.fit.capsules[i].radius);
  }
  EXPECT_FALSE(capstack::fitting::fitMeshFile(obj, Eigen::Vector3d(2, 2, 2), {}, cache).from_cache);  // scale is in the key
  dir.write("cube.obj", std::string(kCubeObj) + "f 1 2 7\n");
  EXPECT_FALSE(capstack::fitting::fitMeshFile(obj, Eigen::Vector3d::Ones(), {}, cache).from_cache);
}

TEST(MeshFit, UrdfMeshErrorsNameTheUrdfLinkAndUri) {
  TempDir dir;
  auto urdf = [&](const std::string& uri) {
    return dir.write("r.urdf", "<robot name=\"r\"><link name=\"base\"><collision><geometry><mesh filename=\"" + uri +
                                   "\"/></geometry></collision></link></robot>");
  };
  const std::string path = urdf("package://nowhere_pkg/m.stl");
  const auto m = capstack::model::loadUrdfFile(path);
  EXPECT_THAT(errorOf([&] { capstack::collision::capsulesFromCollisionGeometry(m, {}); }),
              HasSubstr(path + ": link 'base': collision mesh 'package://nowhere_pkg/m.stl': unknown package"));
  const auto m2 = capstack::model::loadUrdfFile(urdf("missing.stl"));
  EXPECT_THAT(errorOf([&] { capstack::collision::capsulesFromCollisionGeometry(m2, {}); }),
              HasSubstr("link 'base': collision mesh 'missing.stl': " + (dir.path / "missing.stl").string() + ": mesh file not found"));
}

TEST(MeshFit, PackagesResolveThroughTheMapThenTheSearchPath) {
  TempDir dir;
  fs::create_directories(dir.path / "ws" / "my_robot" / "meshes");
  capstack::model::PackageSearchPath search{{(dir.path / "ws").string()}, {}};
  EXPECT_EQ(capstack::model::resolveUri("package://my_robot/meshes/a.stl", {}, "/", search),
            (dir.path / "ws" / "my_robot" / "meshes" / "a.stl").string());
  EXPECT_EQ(capstack::model::resolveUri("package://my_robot/a.stl", {{"my_robot", "/elsewhere"}}, "/", search), "/elsewhere/a.stl");
  EXPECT_EQ(capstack::model::resolveUri("package://other/a.stl", {}, "/", search), "");
  capstack::model::PackageSearchPath ament{{}, {dir.path.string()}};
  fs::create_directories(dir.path / "share" / "my_robot");
  EXPECT_EQ(capstack::model::resolveUri("package://my_robot/a.stl", {}, "/", ament), (dir.path / "share" / "my_robot" / "a.stl").string());
}

// ----- The shipped robots (../shared/models/example-robot-data) ---------------------------------

namespace {

struct RobotFit {
  capstack::model::RobotModel model;
  capstack::collision::DerivedCapsules derived;
  double seconds = 0.0;
};

RobotFit fitRobot(const std::string& erd, const std::string& urdf_rel) {
  RobotFit r;
  r.model = capstack::model::loadUrdfFile(erd + "/" + urdf_rel, {{"example-robot-data", erd}});
  const auto t0 = std::chrono::steady_clock::now();
  r.derived = capstack::collision::capsulesFromCollisionGeometry(r.model, {});  // no cache: really fit
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

// Every used vertex of every collision mesh, in its link frame, against that link's capsules.
int verticesOutside(const RobotFit& r, double* worst) {
  int outside = 0;
  *worst = -1e9;
  for (std::size_t li = 0; li < r.model.links.size(); ++li)
    for (const auto& g : r.model.links[li].collisions) {
      if (g.kind != capstack::model::CollisionGeometry::Kind::Mesh) continue;
      const auto mesh = capstack::mesh::loadMesh(g.mesh_path, g.mesh_scale);
      for (const auto& v : mesh.vertices) {
        const Eigen::Vector3d p = g.X_LG * v;
        double d = 1e9;
        for (const auto& c : r.derived.capsules)
          if (c.link == static_cast<int>(li)) d = std::min(d, capsuleSignedDistance({c.a_L, c.b_L, c.radius}, p));
        *worst = std::max(*worst, d);
        if (d > 0.0) ++outside;
      }
    }
  return outside;
}

void report(const RobotFit& r) {
  for (const auto& m : r.derived.meshes)
    std::printf("  %-20s %d capsule(s)  capsule/hull volume %.2f\n", m.link.c_str(), m.capsules, m.capsule_volume / m.hull_volume);
  std::printf("  fitted in %.3f s\n", r.seconds);
}

}  // namespace

TEST(SharedRobots, PandaMeshesAreCoveredAndCompareToFrankasCapsules) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  CAPSTACK_REQUIRE_SHARED(franka, "models/panda_collision.urdf");
  const RobotFit r = fitRobot(erd, "robots/panda_description/urdf/panda.urdf");
  report(r);
  EXPECT_EQ(r.derived.meshes.size(), 9u);  // link0..7 and the hand; the fingers are boxes
  double worst = 0.0;
  EXPECT_EQ(verticesOutside(r, &worst), 0) << "worst " << worst;
  // The capsule file capstack-fit writes (rounded to 1 nm, radius rounded up) still covers.
  RobotFit reread = r;
  reread.derived.capsules = capstack::collision::parseCapsules(capstack::collision::capsuleFileJson(r.derived.capsules, r.model), r.model);
  ASSERT_EQ(reread.derived.capsules.size(), r.derived.capsules.size());
  EXPECT_EQ(verticesOutside(reread, &worst), 0) << "worst " << worst;

  // Franka's hand-made capsule model of the same arm, per link and in total.
  const auto fm = capstack::model::loadUrdfFile(franka);
  const auto fc = capstack::collision::capsulesFromCollisionGeometry(fm, {});
  std::map<std::string, double> ours, theirs;
  for (const auto& c : r.derived.capsules) ours[r.model.links[static_cast<std::size_t>(c.link)].name] += volume({c.a_L, c.b_L, c.radius});
  for (const auto& c : fc.capsules) theirs[fm.links[static_cast<std::size_t>(c.link)].name] += volume({c.a_L, c.b_L, c.radius});
  double sum_ours = 0.0, sum_theirs = 0.0;
  for (const auto& [link, v] : theirs) {
    if (ours.count(link) == 0) continue;
    std::printf("  %-20s fitted/Franka volume %.2f\n", link.c_str(), ours[link] / v);
    sum_ours += ours[link];
    sum_theirs += v;
  }
  const double ratio = sum_ours / sum_theirs;
  std::printf("  whole arm: fitted/Franka capsule volume %.3f\n", ratio);
  EXPECT_GT(ratio, 0.5);
  EXPECT_LT(ratio, 1.3);
}

TEST(SharedRobots, Ur5MeshesAreCoveredAndColladaVisualsMatchStlCollisions) {
  CAPSTACK_REQUIRE_SHARED(erd, "models/example-robot-data");
  const RobotFit r = fitRobot(erd, "robots/ur_description/urdf/ur5_robot.urdf");
  report(r);
  EXPECT_EQ(r.derived.meshes.size(), 7u);
  double worst = 0.0;
  EXPECT_EQ(verticesOutside(r, &worst), 0) << "worst " << worst;
  // The COLLADA visual meshes (unit and node transforms applied, Z up) fill the same box as the
  // STL collision meshes, to a few millimetres.
  const std::string dir = erd + "/robots/ur_description/meshes/ur5/";
  for (const char* part : {"base", "shoulder", "upperarm", "forearm", "wrist1", "wrist2", "wrist3"}) {
    const auto vis = capstack::mesh::loadMesh(dir + "visual/" + part + ".dae");
    const auto col = capstack::mesh::loadMesh(dir + "collision/" + part + ".stl");
    Eigen::Vector3d vlo = Eigen::Vector3d::Constant(1e9), vhi = -vlo, clo = vlo, chi = -vlo;
    for (const auto& v : vis.vertices) { vlo = vlo.cwiseMin(v); vhi = vhi.cwiseMax(v); }
    for (const auto& v : col.vertices) { clo = clo.cwiseMin(v); chi = chi.cwiseMax(v); }
    EXPECT_LT((vlo - clo).cwiseAbs().maxCoeff(), 0.01) << part << " " << vlo.transpose() << " vs " << clo.transpose();
    EXPECT_LT((vhi - chi).cwiseAbs().maxCoeff(), 0.01) << part << " " << vhi.transpose() << " vs " << chi.transpose();
  }
}
