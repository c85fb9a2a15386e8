// URDF loading: a structural pass with tinyxml2 (for precise errors and for <capsule>, which
// urdfdom drops), then urdfdom for the values, then our own topological model.
#include "capstack/model/robot_model.hpp"

#include <tinyxml2.h>
#include <urdf_parser/urdf_parser.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

namespace capstack::model {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw ModelError(source + ": " + what);
}

bool parseTriple(const char* text, Eigen::Vector3d& out) {
  if (text == nullptr) return false;
  std::istringstream in(text);
  in >> out.x() >> out.y() >> out.z();
  return !in.fail() && out.allFinite();
}

Eigen::Isometry3d originOf(const tinyxml2::XMLElement* parent, const std::string& source,
                           const std::string& where) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  const tinyxml2::XMLElement* origin = parent->FirstChildElement("origin");
  if (origin == nullptr) return X;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero(), rpy = Eigen::Vector3d::Zero();
  if (origin->Attribute("xyz") != nullptr && !parseTriple(origin->Attribute("xyz"), xyz))
    fail(source, where + ": malformed origin xyz");
  if (origin->Attribute("rpy") != nullptr && !parseTriple(origin->Attribute("rpy"), rpy))
    fail(source, where + ": malformed origin rpy");
  X.translation() = xyz;
  X.linear() = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  return X;
}

Eigen::Isometry3d toIsometry(const urdf::Pose& pose) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  X.linear() = Eigen::Quaterniond(pose.rotation.w, pose.rotation.x, pose.rotation.y, pose.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  return X;
}

struct CapsuleElement {
  std::string link;
  CollisionGeometry geometry;
};

struct JointDecl {
  std::string name, parent, child;
};

// Structural checks urdfdom either skips or reports only to its console. Removes <capsule>
// collision elements from the document (handing them back) so that urdfdom accepts the rest.
std::vector<CapsuleElement> checkStructure(tinyxml2::XMLDocument& doc, const std::string& source) {
  tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) fail(source, "no <robot> element");

  std::set<std::string> links;
  std::vector<CapsuleElement> capsules;
  for (tinyxml2::XMLElement* link = robot->FirstChildElement("link"); link != nullptr;
       link = link->NextSiblingElement("link")) {
    const char* name = link->Attribute("name");
    if (name == nullptr || *name == '\0') fail(source, "a <link> without a name (line " + std::to_string(link->GetLineNum()) + ")");
    if (!links.insert(name).second) fail(source, std::string("link '") + name + "' is defined twice");
    std::vector<tinyxml2::XMLElement*> drop;
    for (tinyxml2::XMLElement* col = link->FirstChildElement("collision"); col != nullptr;
         col = col->NextSiblingElement("collision")) {
      tinyxml2::XMLElement* geom = col->FirstChildElement("geometry");
      if (geom == nullptr) fail(source, std::string("link '") + name + "': <collision> without <geometry>");
      tinyxml2::XMLElement* cap = geom->FirstChildElement("capsule");
      if (cap == nullptr) continue;
      CollisionGeometry g;
      g.kind = CollisionGeometry::Kind::Capsule;
      g.name = col->Attribute("name") != nullptr ? col->Attribute("name") : "";
      g.X_LG = originOf(col, source, std::string("link '") + name + "' capsule");
      if (cap->QueryDoubleAttribute("radius", &g.radius) != tinyxml2::XML_SUCCESS ||
          cap->QueryDoubleAttribute("length", &g.length) != tinyxml2::XML_SUCCESS ||
          !std::isfinite(g.radius) || !std::isfinite(g.length) || g.radius <= 0.0 || g.length < 0.0)
        fail(source, std::string("link '") + name + "': <capsule> needs radius > 0 and length >= 0");
      capsules.push_back({name, g});
      drop.push_back(col);
    }
    for (tinyxml2::XMLElement* col : drop) link->DeleteChild(col);
  }
  if (links.empty()) fail(source, "the robot has no links");

  std::map<std::string, JointDecl> by_child;
  std::set<std::string> joint_names;
  std::map<std::string, std::string> mimic_of;
  for (tinyxml2::XMLElement* joint = robot->FirstChildElement("joint"); joint != nullptr;
       joint = joint->NextSiblingElement("joint")) {
    const char* jname = joint->Attribute("name");
    if (jname == nullptr || *jname == '\0') fail(source, "a <joint> without a name (line " + std::to_string(joint->GetLineNum()) + ")");
    const std::string where = std::string("joint '") + jname + "'";
    if (!joint_names.insert(jname).second) fail(source, where + " is defined twice");
    const char* type = joint->Attribute("type");
    if (type == nullptr) fail(source, where + ": missing type");
    const std::string t = type;
    if (t != "fixed" && t != "revolute" && t != "continuous" && t != "prismatic")
      fail(source, where + ": unsupported joint type '" + t + "' (fixed, revolute, continuous, prismatic)");
    const tinyxml2::XMLElement* parent = joint->FirstChildElement("parent");
    const tinyxml2::XMLElement* child = joint->FirstChildElement("child");
    if (parent == nullptr || parent->Attribute("link") == nullptr) fail(source, where + ": missing <parent link=..>");
    if (child == nullptr || child->Attribute("link") == nullptr) fail(source, where + ": missing <child link=..>");
    JointDecl d{jname, parent->Attribute("link"), child->Attribute("link")};
    if (links.count(d.parent) == 0) fail(source, where + ": parent link '" + d.parent + "' is not defined");
    if (links.count(d.child) == 0) fail(source, where + ": child link '" + d.child + "' is not defined");
    if (d.parent == d.child) fail(source, where + ": link '" + d.child + "' is its own parent");
    if (by_child.count(d.child) != 0)
      fail(source, where + ": link '" + d.child + "' already has parent joint '" + by_child[d.child].name + "'");
    if (t != "fixed") {
      const tinyxml2::XMLElement* axis = joint->FirstChildElement("axis");
      Eigen::Vector3d a(1.0, 0.0, 0.0);
      if (axis != nullptr && !parseTriple(axis->Attribute("xyz"), a)) fail(source, where + ": malformed <axis xyz>");
      if (a.norm() < 1e-12) fail(source, where + ": zero axis");
    }
    if (t == "revolute" || t == "prismatic") {
      const tinyxml2::XMLElement* limit = joint->FirstChildElement("limit");
      if (limit == nullptr) fail(source, where + ": a " + t + " joint needs <limit>");
      double lo = 0.0, hi = 0.0;
      limit->QueryDoubleAttribute("lower", &lo);
      limit->QueryDoubleAttribute("upper", &hi);
      if (!std::isfinite(lo) || !std::isfinite(hi) || lo > hi)
        fail(source, where + ": limit lower must not exceed upper");
      double v = 0.0;
      if (limit->QueryDoubleAttribute("velocity", &v) == tinyxml2::XML_SUCCESS && !(v >= 0.0))
        fail(source, where + ": negative velocity limit");
    }
    if (const tinyxml2::XMLElement* mimic = joint->FirstChildElement("mimic")) {
      if (mimic->Attribute("joint") == nullptr) fail(source, where + ": <mimic> without joint");
      mimic_of[jname] = mimic->Attribute("joint");
    }
    by_child[d.child] = d;
  }
  for (const auto& [j, master] : mimic_of)
    if (joint_names.count(master) == 0) fail(source, "joint '" + j + "' mimics undefined joint '" + master + "'");

  std::vector<std::string> roots;
  for (const std::string& l : links)
    if (by_child.count(l) == 0) roots.push_back(l);
  if (roots.empty()) fail(source, "the kinematic graph has a cycle (every link has a parent)");
  // Walking up from every link must reach the root; a loop means a cycle.
  for (const std::string& l : links) {
    std::string cur = l;
    for (std::size_t steps = 0; by_child.count(cur) != 0; ++steps) {
      if (steps > links.size()) fail(source, "the kinematic graph has a cycle through link '" + l + "'");
      cur = by_child[cur].parent;
    }
  }
  if (roots.size() > 1) fail(source, "several root links ('" + roots[0] + "', '" + roots[1] + "'): the robot must be one tree");
  return capsules;
}

CollisionGeometry fromUrdf(const urdf::GeometrySharedPtr& geometry, const urdf::Pose& origin, const std::string& name,
                           const char* element, const std::string& link, const PackageMap& packages,
                           const std::string& base_dir, const std::string& source) {
  CollisionGeometry g;
  g.name = name;
  g.X_LG = toIsometry(origin);
  if (!geometry) fail(source, "link '" + link + "': " + element + " element without geometry");
  const urdf::Geometry& geom = *geometry;
  switch (geom.type) {
    case urdf::Geometry::SPHERE:
      g.kind = CollisionGeometry::Kind::Sphere;
      g.radius = static_cast<const urdf::Sphere&>(geom).radius;
      break;
    case urdf::Geometry::BOX: {
      const auto& b = static_cast<const urdf::Box&>(geom);
      g.kind = CollisionGeometry::Kind::Box;
      g.box_size = Eigen::Vector3d(b.dim.x, b.dim.y, b.dim.z);
      break;
    }
    case urdf::Geometry::CYLINDER: {
      const auto& cy = static_cast<const urdf::Cylinder&>(geom);
      g.kind = CollisionGeometry::Kind::Cylinder;
      g.radius = cy.radius;
      g.length = cy.length;
      break;
    }
    case urdf::Geometry::MESH: {
      const auto& m = static_cast<const urdf::Mesh&>(geom);
      g.kind = CollisionGeometry::Kind::Mesh;
      g.mesh_uri = m.filename;
      g.mesh_path = resolveUri(m.filename, packages, base_dir);
      g.mesh_scale = Eigen::Vector3d(m.scale.x, m.scale.y, m.scale.z);
      break;
    }
  }
  return g;
}

CollisionGeometry fromUrdf(const urdf::Collision& c, const std::string& link, const PackageMap& packages,
                           const std::string& base_dir, const std::string& source) {
  return fromUrdf(c.geometry, c.origin, c.name, "collision", link, packages, base_dir, source);
}

VisualGeometry fromUrdf(const urdf::Visual& v, const std::string& link, const PackageMap& packages,
                        const std::string& base_dir, const std::string& source) {
  VisualGeometry out;
  out.geometry = fromUrdf(v.geometry, v.origin, v.name, "visual", link, packages, base_dir, source);
  out.material = v.material_name;
  if (v.material) {
    const urdf::Color& c = v.material->color;
    out.rgba = Eigen::Vector4d(c.r, c.g, c.b, c.a);
    out.has_color = out.rgba.allFinite();
  }
  return out;
}

RobotModel build(const std::string& xml, const PackageMap& packages, const std::string& source,
                 const std::string& base_dir) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    fail(source, std::string("malformed XML at line ") + std::to_string(doc.ErrorLineNum()) + ": " +
                     (doc.ErrorStr() != nullptr ? doc.ErrorStr() : "parse error"));
  std::vector<CapsuleElement> capsules = checkStructure(doc, source);
  tinyxml2::XMLPrinter printer;
  doc.Print(&printer);

  const urdf::ModelInterfaceSharedPtr urdf_model = urdf::parseURDF(printer.CStr());
  if (!urdf_model) fail(source, "urdfdom rejected the description (see its message above)");

  RobotModel model;
  model.name = urdf_model->getName();
  model.source = source;
  const urdf::LinkConstSharedPtr root = urdf_model->getRoot();
  if (!root) fail(source, "no root link");

  // Breadth-first: parents before children, siblings in file order of their joints.
  std::vector<urdf::LinkConstSharedPtr> order{root};
  for (std::size_t i = 0; i < order.size(); ++i)
    for (const urdf::LinkSharedPtr& child : order[i]->child_links) order.push_back(child);
  std::map<std::string, int> link_index;
  for (const urdf::LinkConstSharedPtr& l : order) {
    link_index[l->name] = static_cast<int>(model.links.size());
    Link link;
    link.name = l->name;
    for (const urdf::CollisionSharedPtr& c : l->collision_array)
      if (c) link.collisions.push_back(fromUrdf(*c, l->name, packages, base_dir, source));
    for (const urdf::VisualSharedPtr& v : l->visual_array)
      if (v) link.visuals.push_back(fromUrdf(*v, l->name, packages, base_dir, source));
    model.links.push_back(std::move(link));
  }
  for (const CapsuleElement& c : capsules) model.links[static_cast<std::size_t>(link_index.at(c.link))].collisions.push_back(c.geometry);

  std::map<std::string, int> joint_index;
  for (std::size_t i = 1; i < order.size(); ++i) {
    const urdf::JointConstSharedPtr& uj = order[i]->parent_joint;
    Joint j;
    j.name = uj->name;
    j.parent_link = link_index.at(uj->parent_link_name);
    j.child_link = link_index.at(uj->child_link_name);
    j.X_PJ = toIsometry(uj->parent_to_joint_origin_transform);
    switch (uj->type) {
      case urdf::Joint::REVOLUTE: j.type = JointType::Revolute; break;
      case urdf::Joint::CONTINUOUS: j.type = JointType::Continuous; break;
      case urdf::Joint::PRISMATIC: j.type = JointType::Prismatic; break;
      case urdf::Joint::FIXED: j.type = JointType::Fixed; break;
      default: fail(source, "joint '" + j.name + "': unsupported type");
    }
    if (j.type != JointType::Fixed) {
      const Eigen::Vector3d a(uj->axis.x, uj->axis.y, uj->axis.z);
      if (a.norm() < 1e-12) fail(source, "joint '" + j.name + "': zero axis");
      j.axis = a.normalized();
    }
    model.links[static_cast<std::size_t>(j.child_link)].parent_joint = static_cast<int>(model.joints.size());
    joint_index[j.name] = static_cast<int>(model.joints.size());
    model.joints.push_back(j);
  }

  // Independent coordinates first, then mimic joints follow their (transitive) master.
  std::vector<double> lower, upper, vmax, amax;
  for (std::size_t ji = 0; ji < model.joints.size(); ++ji) {
    Joint& j = model.joints[ji];
    const urdf::JointConstSharedPtr uj = urdf_model->getJoint(j.name);
    if (j.type == JointType::Fixed || uj->mimic) continue;
    j.q_index = model.nq++;
    model.q_names.push_back(j.name);
    model.q_joint.push_back(static_cast<int>(ji));
    double lo = -kInf, hi = kInf, v = kInf;
    if (uj->limits) {
      if (j.type != JointType::Continuous) { lo = uj->limits->lower; hi = uj->limits->upper; }
      if (uj->limits->velocity > 0.0) v = uj->limits->velocity;
    }
    lower.push_back(lo);
    upper.push_back(hi);
    vmax.push_back(v);
    amax.push_back(j.type == JointType::Prismatic ? kDefaultLinearAcceleration : kDefaultAcceleration);
  }
  for (Joint& j : model.joints) {
    const urdf::JointConstSharedPtr uj = urdf_model->getJoint(j.name);
    if (j.type == JointType::Fixed || !uj->mimic) continue;
    // value_j = m1 * (m2 * (... q_master ...) + o2) + o1, accumulated from the master outwards.
    std::vector<urdf::JointConstSharedPtr> chain;
    urdf::JointConstSharedPtr cur = uj;
    while (cur->mimic) {
      if (chain.size() > model.joints.size()) fail(source, "joint '" + j.name + "': mimic chain loops");
      chain.push_back(cur);
      const urdf::JointConstSharedPtr next = urdf_model->getJoint(cur->mimic->joint_name);
      if (!next) fail(source, "joint '" + j.name + "' mimics undefined joint '" + cur->mimic->joint_name + "'");
      cur = next;
    }
    double mult = 1.0, off = 0.0;
    for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
      off = (*it)->mimic->multiplier * off + (*it)->mimic->offset;
      mult *= (*it)->mimic->multiplier;
    }
    const int master = joint_index.at(cur->name);
    if (model.joints[static_cast<std::size_t>(master)].type == JointType::Fixed)
      fail(source, "joint '" + j.name + "' mimics fixed joint '" + cur->name + "'");
    j.q_index = model.joints[static_cast<std::size_t>(master)].q_index;
    j.multiplier = mult;
    j.offset = off;
    j.is_mimic = true;
  }
  model.q_lower = Eigen::Map<Eigen::VectorXd>(lower.data(), static_cast<Eigen::Index>(lower.size()));
  model.q_upper = Eigen::Map<Eigen::VectorXd>(upper.data(), static_cast<Eigen::Index>(upper.size()));
  model.v_max = Eigen::Map<Eigen::VectorXd>(vmax.data(), static_cast<Eigen::Index>(vmax.size()));
  model.a_max = Eigen::Map<Eigen::VectorXd>(amax.data(), static_cast<Eigen::Index>(amax.size()));

  model.support.resize(model.links.size());
  for (std::size_t li = 1; li < model.links.size(); ++li) {
    const Joint& pj = model.joints[static_cast<std::size_t>(model.links[li].parent_joint)];
    model.support[li] = model.support[static_cast<std::size_t>(pj.parent_link)];
    if (pj.q_index >= 0) model.support[li].push_back(model.links[li].parent_joint);
  }
  return model;
}

}  // namespace

PackageSearchPath PackageSearchPath::fromEnvironment() {
  auto split = [](const char* v) {
    std::vector<std::string> out;
    if (v == nullptr) return out;
    std::string s = v;
    for (std::size_t start = 0; start <= s.size();) {
      const std::size_t end = std::min(s.find(':', start), s.size());
      if (end > start) out.push_back(s.substr(start, end - start));
      start = end + 1;
    }
    return out;
  };
  return {split(std::getenv("ROS_PACKAGE_PATH")), split(std::getenv("AMENT_PREFIX_PATH"))};
}

std::string PackageSearchPath::find(const std::string& package) const {
  namespace fs = std::filesystem;
  std::error_code ec;
  for (const std::string& d : package_dirs) {
    if (fs::path(d).filename() == package && fs::is_directory(d, ec)) return d;
    if (fs::is_directory(fs::path(d) / package, ec)) return (fs::path(d) / package).string();
  }
  for (const std::string& p : prefixes)
    if (fs::is_directory(fs::path(p) / "share" / package, ec)) return (fs::path(p) / "share" / package).string();
  return "";
}

std::string resolveUri(const std::string& uri, const PackageMap& packages, const std::string& base_dir) {
  return resolveUri(uri, packages, base_dir, PackageSearchPath::fromEnvironment());
}

std::string resolveUri(const std::string& uri, const PackageMap& packages, const std::string& base_dir,
                       const PackageSearchPath& search) {
  const std::string pkg_prefix = "package://";
  const std::string file_prefix = "file://";
  if (uri.rfind(pkg_prefix, 0) == 0) {
    const std::string rest = uri.substr(pkg_prefix.size());
    const std::size_t slash = rest.find('/');
    const std::string pkg = rest.substr(0, slash);
    const auto it = packages.find(pkg);
    const std::string dir = it != packages.end() ? it->second : search.find(pkg);
    if (dir.empty()) return "";
    return slash == std::string::npos ? dir : (std::filesystem::path(dir) / rest.substr(slash + 1)).string();
  }
  if (uri.rfind(file_prefix, 0) == 0) return uri.substr(file_prefix.size());
  if (!uri.empty() && uri[0] == '/') return uri;
  return (std::filesystem::path(base_dir) / uri).string();
}

RobotModel loadUrdfString(const std::string& xml, const PackageMap& packages, const std::string& source) {
  return build(xml, packages, source, std::filesystem::current_path().string());
}

RobotModel loadUrdfFile(const std::string& path, const PackageMap& packages) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ModelError(path + ": cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  return build(text.str(), packages, path, std::filesystem::path(path).parent_path().string());
}

int RobotModel::linkIndex(const std::string& link_name) const {
  for (std::size_t i = 0; i < links.size(); ++i)
    if (links[i].name == link_name) return static_cast<int>(i);
  return -1;
}

int RobotModel::jointIndex(const std::string& joint_name) const {
  for (std::size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == joint_name) return static_cast<int>(i);
  return -1;
}

int RobotModel::qIndex(const std::string& joint_name) const {
  for (std::size_t i = 0; i < q_names.size(); ++i)
    if (q_names[i] == joint_name) return static_cast<int>(i);
  return -1;
}

int RobotModel::requireLink(const std::string& link_name) const {
  const int i = linkIndex(link_name);
  if (i < 0) throw ModelError(source + ": unknown link '" + link_name + "'");
  return i;
}

Eigen::VectorXd RobotModel::neutralConfiguration() const {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(nq);
  return q.cwiseMax(q_lower).cwiseMin(q_upper);
}

}  // namespace capstack::model
