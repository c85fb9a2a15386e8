#include "robot/mujoco_robot.hpp"

#include "capstack/model/urdf_dynamics.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace capstack::server {
namespace {

// MuJoCo 2.2.2 reads a model only from a file or its virtual file system: the document goes in
// as an in-memory file.
mjModel* compile(const std::string& xml) {
  auto vfs = std::make_unique<mjVFS>();
  mj_defaultVFS(vfs.get());
  const char* file = "capstack.xml";
  if (mj_makeEmptyFileVFS(vfs.get(), file, static_cast<int>(xml.size())) != 0) throw std::runtime_error("MuJoCo: cannot create the in-memory model file");
  const int i = mj_findFileVFS(vfs.get(), file);
  std::memcpy(vfs->filedata[i], xml.data(), xml.size());
  char error[1024] = "";
  mjModel* m = mj_loadXML(file, vfs.get(), error, sizeof error);
  mj_deleteVFS(vfs.get());
  if (m == nullptr) throw std::runtime_error(std::string("MuJoCo rejected the generated MJCF: ") + error);
  return m;
}

int require(const mjModel* m, int type, const std::string& name) {
  const int id = mj_name2id(m, type, name.c_str());
  if (id < 0) throw std::runtime_error("MuJoCo model: no '" + name + "'");
  return id;
}

}  // namespace

MujocoRobot::MujocoRobot(const model::RobotModel& model, const collision::CollisionMatrix& collisions,
                         const MujocoOptions& options, double control_period, const Eigen::VectorXd& q0)
    : model_(model), options_(options), qdot_(Eigen::VectorXd::Zero(model.nq)), qdot_command_(Eigen::VectorXd::Zero(model.nq)),
      period_(control_period) {
  if (!(control_period > 0.0)) throw std::invalid_argument("MuJoCo backend: the control period must be > 0");
  // Whole substeps per control period, each at most the configured timestep and at most 1 ms.
  const double dt_max = std::min(options.mjcf.timestep, 1e-3);
  substeps_ = std::max(1, static_cast<int>(std::ceil(control_period / dt_max - 1e-9)));
  options_.mjcf.timestep = control_period / substeps_;
  mjcf_ = writeMjcf(model, model::loadUrdfDynamics(model), collisions, options_.mjcf);
  m_ = compile(mjcf_);
  d_ = mj_makeData(m_);
  if (d_ == nullptr) {
    mj_deleteModel(m_);
    throw std::runtime_error("MuJoCo: cannot allocate the simulation data");
  }
  for (int i = 0; i < model.nq; ++i) {
    const std::string& name = model.q_names[static_cast<std::size_t>(i)];
    const int j = require(m_, mjOBJ_JOINT, name);
    qpos_.push_back(m_->jnt_qposadr[j]);
    dof_.push_back(m_->jnt_dofadr[j]);
    actuator_.push_back(require(m_, mjOBJ_ACTUATOR, servoName(name)));
  }
  qacc_command_.assign(static_cast<std::size_t>(m_->nv), 0.0);
  inertia_force_.assign(static_cast<std::size_t>(m_->nv), 0.0);
  for (const auto& c : collisions.capsules()) capsule_geom_.push_back(require(m_, mjOBJ_GEOM, capsuleGeomName(c.name)));
  for (std::size_t s = 0; s < collisions.objects().size(); ++s) {
    const std::string n = objectName(static_cast<int>(s));
    object_geom_.push_back(require(m_, mjOBJ_GEOM, n));
    object_body_.push_back(m_->body_mocapid[require(m_, mjOBJ_BODY, n)]);
    object_shape_.push_back(-1);
  }
  place(q0);
}

MujocoRobot::~MujocoRobot() {
  mj_deleteData(d_);
  mj_deleteModel(m_);
}

std::string MujocoRobot::name() const {
  return "MuJoCo " + std::string(mj_versionString()) + " physics, " + std::to_string(substeps_) + " substeps of " +
         std::to_string(m_->opt.timestep * 1e3).substr(0, 5) + " ms per tick";
}

void MujocoRobot::place(const Eigen::VectorXd& q) {
  mj_resetData(m_, d_);
  // Mimic joints follow their master.
  for (const auto& j : model_.joints) {
    if (j.q_index < 0) continue;
    const int id = mj_name2id(m_, mjOBJ_JOINT, j.name.c_str());
    d_->qpos[m_->jnt_qposadr[id]] = j.multiplier * q[j.q_index] + j.offset;
  }
  for (int i = 0; i < model_.nq; ++i) d_->ctrl[actuator_[static_cast<std::size_t>(i)]] = q[i];
  mj_forward(m_, d_);
  qdot_.setZero();
  qdot_command_.setZero();
  bad_qacc_warnings_ = d_->warning[mjWARN_BADQACC].number;
}

bool MujocoRobot::read(Eigen::VectorXd& q) {
  for (int i = 0; i < model_.nq; ++i) {
    q[i] = d_->qpos[qpos_[static_cast<std::size_t>(i)]];
    qdot_[i] = d_->qvel[dof_[static_cast<std::size_t>(i)]];
  }
  return true;
}

void MujocoRobot::syncObjects(const collision::CollisionMatrix& collisions) {
  const auto& objects = collisions.objects();
  for (std::size_t s = 0; s < objects.size() && s < object_geom_.size(); ++s) {
    const auto& o = objects[s];
    const int g = object_geom_[s];
    mjtNum* pos = d_->mocap_pos + 3 * object_body_[s];
    mjtNum* quat = d_->mocap_quat + 4 * object_body_[s];
    if (!o.active) {
      pos[0] = 0.0, pos[1] = 0.0, pos[2] = -100.0;
      continue;
    }
    const Eigen::Vector3d p = o.X_WO.translation();
    const Eigen::Quaterniond r(o.X_WO.linear());
    pos[0] = p.x(), pos[1] = p.y(), pos[2] = p.z();
    quat[0] = r.w(), quat[1] = r.x(), quat[2] = r.y(), quat[3] = r.z();
    // The slot's shape may change: MuJoCo collides by the geom's current type and size, and
    // culls by its bounding radius.
    mjtNum* size = m_->geom_size + 3 * g;
    if (const auto* sp = std::get_if<geometry::Sphere>(&o.shape)) {
      m_->geom_type[g] = mjGEOM_SPHERE;
      size[0] = sp->radius;
      m_->geom_rbound[g] = sp->radius;
    } else if (const auto* bx = std::get_if<geometry::Box>(&o.shape)) {
      m_->geom_type[g] = mjGEOM_BOX;
      for (int k = 0; k < 3; ++k) size[k] = bx->size[k] / 2;
      m_->geom_rbound[g] = bx->size.norm() / 2;
    } else if (const auto* cp = std::get_if<geometry::Capsule>(&o.shape)) {
      m_->geom_type[g] = mjGEOM_CAPSULE;
      size[0] = cp->radius;
      size[1] = cp->length / 2;
      m_->geom_rbound[g] = cp->radius + cp->length / 2;
    }
  }
}

void MujocoRobot::write(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) {
  for (int i = 0; i < model_.nq; ++i)
    qacc_command_[static_cast<std::size_t>(dof_[static_cast<std::size_t>(i)])] = (qdot[i] - qdot_command_[i]) / period_;
  qdot_command_ = qdot;
  for (int k = 0; k < substeps_; ++k) step(q, qdot);
}

void MujocoRobot::step(const Eigen::VectorXd& q, const Eigen::VectorXd& qdot) {
  mj_step1(m_, d_);  // positions and velocities: qfrc_bias and the inertia at the current state
  if (options_.inertia_feedforward) mj_mulM(m_, d_, inertia_force_.data(), qacc_command_.data());
  for (int i = 0; i < model_.nq; ++i) {
    const auto a = static_cast<std::size_t>(i);
    const auto dof = static_cast<std::size_t>(dof_[a]);
    const double kp = options_.mjcf.kp[i], kv = options_.mjcf.kv[i], effort = options_.mjcf.effort[i];
    const double ff = (options_.bias_compensation ? d_->qfrc_bias[dof] : 0.0) + (options_.inertia_feedforward ? inertia_force_[dof] : 0.0);
    d_->ctrl[actuator_[a]] = q[i] + (kv * qdot[i] + ff) / kp;
    // The force the servo asks for before MuJoCo clamps it to ±effort.
    const double demanded = kp * (q[i] - d_->qpos[qpos_[a]]) + kv * (qdot[i] - d_->qvel[dof_[a]]) + ff;
    const double ratio = std::abs(demanded) / effort;
    if (ratio > stats_.max_effort_ratio) {
      stats_.max_effort_ratio = ratio;
      stats_.max_effort_joint = i;
    }
    if (ratio > 1.0) ++stats_.saturated_substeps;
  }
  mj_step2(m_, d_);
  ++stats_.substeps;
  if (d_->warning[mjWARN_BADQACC].number != bad_qacc_warnings_) {
    bad_qacc_warnings_ = d_->warning[mjWARN_BADQACC].number;
    stats_.finite = false;
  }
  for (int i = 0; i < m_->nq; ++i) stats_.finite = stats_.finite && std::isfinite(d_->qpos[i]);
  for (int i = 0; i < m_->nv; ++i) stats_.finite = stats_.finite && std::isfinite(d_->qvel[i]);
}

}  // namespace capstack::server
