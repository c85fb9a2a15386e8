#include "robot/mjcf_writer.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace capstack::server {
namespace {

// The shortest text that reads back as the same double (%.15g, else %.17g).
std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  if (std::strtod(buf, nullptr) != v) std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string vec(const Eigen::Vector3d& v) { return num(v.x()) + " " + num(v.y()) + " " + num(v.z()); }

// MuJoCo's quaternion order is w x y z.
std::string quat(const Eigen::Matrix3d& R) {
  const Eigen::Quaterniond q(R);
  return num(q.w()) + " " + num(q.x()) + " " + num(q.y()) + " " + num(q.z());
}

std::string escape(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// Links without an <inertial> (or with a zero mass) get this much, so that MuJoCo accepts moving
// bodies; it is far below any real link's.
constexpr double kMinMass = 1e-3;          // [kg]
constexpr double kMinInertia = 1e-6;       // [kg m²]

class Writer {
 public:
  Writer(const model::RobotModel& m, const model::RobotDynamics& d, const collision::CollisionMatrix& cm,
         const MjcfOptions& o)
      : m_(m), d_(d), cm_(cm), o_(o), children_(m.links.size()) {
    for (std::size_t j = 0; j < m.joints.size(); ++j) children_[static_cast<std::size_t>(m.joints[j].parent_link)].push_back(static_cast<int>(j));
  }

  std::string write() {
    out_ << "<mujoco model=\"" << escape(m_.name) << "\">\n";
    out_ << "  <!-- written by capstack from " << escape(m_.source) << " -->\n";
    out_ << "  <compiler angle=\"radian\" inertiafromgeom=\"false\"/>\n";
    out_ << "  <option timestep=\"" << num(o_.timestep) << "\" gravity=\"" << vec(o_.gravity)
         << "\" integrator=\"implicit\"/>\n";
    // Room for several contacts per detected pair (parallel capsules give two, a box more), and
    // four pyramid rows per contact plus the joint limits.
    const int ncon = std::max(100, 4 * cm_.pairCount());
    out_ << "  <size nconmax=\"" << ncon << "\" njmax=\"" << 4 * ncon + 2 * m_.nq << "\"/>\n";
    out_ << "  <worldbody>\n";
    body(0, 2);
    for (std::size_t s = 0; s < cm_.objects().size(); ++s) {
      const std::string n = escape(objectName(static_cast<int>(s)));
      // Parked far below the robot until the slot holds an object.
      out_ << "    <body name=\"" << n << "\" mocap=\"true\" pos=\"0 0 -100\">\n"
           << "      <geom name=\"" << n << "\" type=\"sphere\" size=\"0.05\" contype=\"0\" conaffinity=\"0\" rgba=\"0.9 0.5 0.1 0.5\"/>\n"
           << "    </body>\n";
    }
    out_ << "  </worldbody>\n";
    equalities();
    actuators();
    contacts();
    out_ << "</mujoco>\n";
    return out_.str();
  }

 private:
  std::string pad(int depth) const { return std::string(static_cast<std::size_t>(2 * depth), ' '); }

  void body(int link, int depth) {
    const auto& l = m_.links[static_cast<std::size_t>(link)];
    const std::string p = pad(depth);
    if (link != 0) {
      const auto& j = m_.joints[static_cast<std::size_t>(l.parent_joint)];
      out_ << p << "<body name=\"" << escape(l.name) << "\" pos=\"" << vec(j.X_PJ.translation()) << "\" quat=\""
           << quat(j.X_PJ.linear()) << "\">\n";
      inertial(link, depth + 1);
      if (j.type != model::JointType::Fixed) joint(l.parent_joint, depth + 1);
    }
    for (std::size_t c = 0; c < cm_.capsules().size(); ++c) {
      const auto& cap = cm_.capsules()[c];
      if (cap.link != link) continue;
      out_ << p << "  <geom name=\"" << escape(capsuleGeomName(cap.name)) << "\" ";
      if ((cap.b_L - cap.a_L).norm() < 1e-9)
        out_ << "type=\"sphere\" pos=\"" << vec(cap.a_L) << "\"";
      else
        out_ << "type=\"capsule\" fromto=\"" << vec(cap.a_L) << " " << vec(cap.b_L) << "\"";
      out_ << " size=\"" << num(cap.radius) << "\" contype=\"0\" conaffinity=\"0\" rgba=\"0.6 0.7 0.8 1\"/>\n";
    }
    for (const int j : children_[static_cast<std::size_t>(link)]) body(m_.joints[static_cast<std::size_t>(j)].child_link, link == 0 ? depth : depth + 1);
    if (link != 0) out_ << p << "</body>\n";
  }

  void inertial(int link, int depth) {
    const auto& in = d_.links[static_cast<std::size_t>(link)];
    Eigen::Vector3d pos = Eigen::Vector3d::Zero();
    Eigen::Matrix3d I = Eigen::Matrix3d::Identity() * kMinInertia;
    double mass = kMinMass;
    if (in.present && in.mass > 0.0) {
      pos = in.X_LI.translation();
      mass = in.mass;
      const Eigen::Matrix3d R = in.X_LI.linear();
      I = R * in.inertia * R.transpose();  // about the centre of mass, in the link frame
    }
    out_ << pad(depth) << "<inertial pos=\"" << vec(pos) << "\" mass=\"" << num(mass) << "\" fullinertia=\"" << num(I(0, 0)) << " "
         << num(I(1, 1)) << " " << num(I(2, 2)) << " " << num(I(0, 1)) << " " << num(I(0, 2)) << " " << num(I(1, 2)) << "\"/>\n";
  }

  void joint(int ji, int depth) {
    const auto& j = m_.joints[static_cast<std::size_t>(ji)];
    const auto& jd = d_.joints[static_cast<std::size_t>(ji)];
    out_ << pad(depth) << "<joint name=\"" << escape(j.name) << "\" type=\"" << (j.type == model::JointType::Prismatic ? "slide" : "hinge")
         << "\" axis=\"" << vec(j.axis) << "\"";
    if (!j.is_mimic && j.q_index >= 0) {
      const auto q = static_cast<Eigen::Index>(j.q_index);
      if (std::isfinite(m_.q_lower[q]) && std::isfinite(m_.q_upper[q]))
        out_ << " limited=\"true\" range=\"" << num(m_.q_lower[q]) << " " << num(m_.q_upper[q]) << "\"";
      out_ << " armature=\"" << num(o_.armature[q]) << "\"";
    }
    if (jd.damping > 0.0) out_ << " damping=\"" << num(jd.damping) << "\"";
    if (jd.friction > 0.0) out_ << " frictionloss=\"" << num(jd.friction) << "\"";
    out_ << "/>\n";
  }

  void equalities() {
    bool any = false;
    for (const auto& j : m_.joints) {
      if (!j.is_mimic) continue;
      if (!any) out_ << "  <equality>\n";
      any = true;
      const auto& master = m_.joints[static_cast<std::size_t>(m_.q_joint[static_cast<std::size_t>(j.q_index)])];
      out_ << "    <joint joint1=\"" << escape(j.name) << "\" joint2=\"" << escape(master.name) << "\" polycoef=\"" << num(j.offset) << " "
           << num(j.multiplier) << " 0 0 0\"/>\n";
    }
    if (any) out_ << "  </equality>\n";
  }

  // A position servo: force = kp (ctrl − q) − kv q̇, clamped to ±effort. The backend sets
  // ctrl = q_c + (kv q̇_c + τ_ff)/kp, so force = kp (q_c − q) + kv (q̇_c − q̇) + τ_ff.
  void actuators() {
    if (m_.nq == 0) return;
    out_ << "  <actuator>\n";
    for (int i = 0; i < m_.nq; ++i) {
      const std::string& name = m_.q_names[static_cast<std::size_t>(i)];
      const double kp = o_.kp[i], kv = o_.kv[i], e = o_.effort[i];
      out_ << "    <general name=\"" << escape(servoName(name)) << "\" joint=\"" << escape(name) << "\" gainprm=\"" << num(kp)
           << "\" biastype=\"affine\" biasprm=\"0 " << num(-kp) << " " << num(-kv) << "\" ctrllimited=\"false\"";
      if (std::isfinite(e)) out_ << " forcelimited=\"true\" forcerange=\"" << num(-e) << " " << num(e) << "\"";
      out_ << "/>\n";
    }
    out_ << "  </actuator>\n";
  }

  // Detected within d_s + detection_margin, acted on only when they touch (gap = margin).
  void contacts() {
    if (cm_.pairCount() == 0) return;
    out_ << "  <contact>\n";
    for (const auto& pair : cm_.pairs()) {
      const int p = static_cast<int>(&pair - cm_.pairs().data());
      const double margin = cm_.params(p).d_s + o_.detection_margin;
      const std::string b = pair.isObjectPair() ? objectName(pair.object) : capsuleGeomName(cm_.capsules()[static_cast<std::size_t>(pair.b)].name);
      out_ << "    <pair geom1=\"" << escape(capsuleGeomName(cm_.capsules()[static_cast<std::size_t>(pair.a)].name)) << "\" geom2=\""
           << escape(b) << "\" condim=\"3\" margin=\"" << num(margin) << "\" gap=\"" << num(margin) << "\"/>\n";
    }
    out_ << "  </contact>\n";
  }

  const model::RobotModel& m_;
  const model::RobotDynamics& d_;
  const collision::CollisionMatrix& cm_;
  const MjcfOptions& o_;
  std::vector<std::vector<int>> children_;
  std::ostringstream out_;
};

}  // namespace

std::string capsuleGeomName(const std::string& capsule) { return "capsule:" + capsule; }
std::string objectName(int slot) { return "object:" + std::to_string(slot); }
std::string servoName(const std::string& joint) { return "servo:" + joint; }

std::string writeMjcf(const model::RobotModel& model, const model::RobotDynamics& dynamics,
                      const collision::CollisionMatrix& collisions, const MjcfOptions& options) {
  const auto nq = static_cast<Eigen::Index>(model.nq);
  if (options.kp.size() != nq || options.kv.size() != nq || options.effort.size() != nq || options.armature.size() != nq)
    throw std::invalid_argument("MJCF: kp, kv, effort and armature need one value per joint (" + std::to_string(model.nq) + ")");
  if (!((options.kp.array() > 0.0).all() && (options.kv.array() >= 0.0).all() && (options.effort.array() > 0.0).all() &&
        (options.armature.array() >= 0.0).all() && options.kp.allFinite() && options.kv.allFinite() && options.armature.allFinite()))
    throw std::invalid_argument("MJCF: kp and effort must be > 0, kv and armature >= 0, all finite but effort");
  if (!(options.timestep > 0.0) || !std::isfinite(options.timestep)) throw std::invalid_argument("MJCF: timestep must be > 0");
  if (dynamics.links.size() != model.links.size() || dynamics.joints.size() != model.joints.size())
    throw std::invalid_argument("MJCF: the dynamics were not loaded for this model");
  return Writer(model, dynamics, collisions, options).write();
}

}  // namespace capstack::server
