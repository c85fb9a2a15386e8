// Mesh files through assimp: every mesh of the scene graph with its node transforms, triangles only.
#include "capstack/mesh/triangle_mesh.hpp"

#include "capstack/model/robot_model.hpp"

#include <assimp/Importer.hpp>
#include <assimp/config.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <Eigen/Geometry>

#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>

namespace capstack::mesh {
namespace {

Eigen::Matrix4d toEigen(const aiMatrix4x4& m) {
  Eigen::Matrix4d out;
  out << m.a1, m.a2, m.a3, m.a4, m.b1, m.b2, m.b3, m.b4, m.c1, m.c2, m.c3, m.c4, m.d1, m.d2, m.d3, m.d4;
  return out;
}

struct Collector {
  const aiScene* scene = nullptr;
  Eigen::Vector3d scale;
  TriangleMesh out;
  std::map<std::tuple<double, double, double>, int> index;  // position -> vertex, joins duplicates

  int vertex(const Eigen::Vector3d& p) {
    const auto [it, inserted] = index.emplace(std::make_tuple(p.x(), p.y(), p.z()), static_cast<int>(out.vertices.size()));
    if (inserted) out.vertices.push_back(p);
    return it->second;
  }

  void node(const aiNode* n, const Eigen::Matrix4d& parent) {
    const Eigen::Matrix4d X = parent * toEigen(n->mTransformation);
    for (unsigned k = 0; k < n->mNumMeshes; ++k) {
      const aiMesh* m = scene->mMeshes[n->mMeshes[k]];
      for (unsigned f = 0; f < m->mNumFaces; ++f) {
        const aiFace& face = m->mFaces[f];
        if (face.mNumIndices != 3) continue;  // points and lines (triangulated otherwise)
        std::array<int, 3> tri{};
        for (int c = 0; c < 3; ++c) {
          const aiVector3D& v = m->mVertices[face.mIndices[c]];
          const Eigen::Vector4d p = X * Eigen::Vector4d(v.x, v.y, v.z, 1.0);
          tri[static_cast<std::size_t>(c)] = vertex(p.head<3>().cwiseProduct(scale));
        }
        out.triangles.push_back(tri);
      }
    }
    for (unsigned c = 0; c < n->mNumChildren; ++c) node(n->mChildren[c], X);
  }
};

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw model::ModelError(path + ": " + what); }

}  // namespace

TriangleMesh loadMesh(const std::string& path, const Eigen::Vector3d& scale) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "mesh file not found");
  if (!scale.allFinite() || (scale.array() == 0.0).any()) fail(path, "mesh scale must be finite and non-zero");
  Assimp::Importer importer;
  // ROS meshes are Z-up whatever the COLLADA <up_axis> says (RViz and MoveIt ignore it too).
  importer.SetPropertyBool(AI_CONFIG_IMPORT_COLLADA_IGNORE_UP_DIRECTION, true);
  const aiScene* scene = importer.ReadFile(path, aiProcess_Triangulate);
  if (scene == nullptr || scene->mRootNode == nullptr) fail(path, std::string("cannot read mesh: ") + importer.GetErrorString());
  Collector c;
  c.scene = scene;
  c.scale = scale;
  c.node(scene->mRootNode, Eigen::Matrix4d::Identity());
  if (c.out.triangles.empty()) fail(path, "the mesh holds no triangle");
  if (!std::all_of(c.out.vertices.begin(), c.out.vertices.end(), [](const Eigen::Vector3d& v) { return v.allFinite(); }))
    fail(path, "the mesh has non-finite vertices");
  return std::move(c.out);
}

std::uint64_t fileContentHash(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "mesh file not found");
  std::uint64_t h = 1469598103934665603ULL;
  char buf[1 << 14];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buf[i]);
      h *= 1099511628211ULL;
    }
    if (!in) break;
  }
  return h;
}

}  // namespace capstack::mesh
