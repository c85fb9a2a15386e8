#include "loop/skeleton_driver.hpp"

#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/collision_avoidance_task.hpp"
#include "capstack/tasks/gaze_task.hpp"
#include "capstack/tasks/joint_tasks.hpp"
#include "capstack/tasks/multi_point_task.hpp"

#include <array>
#include <stdexcept>

namespace capstack::server {
namespace {

using nlohmann::json;
namespace rt = capstack::retargeting;

// Multi-point task point names the targets go to, in SkeletonSnap::targets order.
constexpr std::array<const char*, SkeletonSnap::kTargets> kTargetNames = {"left_elbow", "left_wrist", "right_elbow", "right_wrist"};

[[noreturn]] void fail(std::string code, std::string message) { throw SkeletonError{std::move(code), std::move(message)}; }

std::string formatList() { return "mediapipe_pose, coco17, body25, kinect_v2, joints"; }

}  // namespace

SkeletonDriver::SkeletonDriver(const scenario::SkeletonSetup& setup, const model::RobotModel& model, const Eigen::VectorXd& home)
    : setup_(setup), retargeter_(setup.enabled ? std::make_unique<rt::Retargeter>(model, setup.retarget) : nullptr), home_kin_(model) {
  kinematics::forwardKinematics(model, home_kin_, home);
  snap_.source.reserve(64);
  points_.reserve(protocol::kMaxSkeletonPoints);
  resolveArmLinks(model);
}

void SkeletonDriver::resolveArmLinks(const model::RobotModel& model) {
  wrist_links_[0] = model.linkIndex(setup_.retarget.left.wrist);
  wrist_links_[1] = model.linkIndex(setup_.retarget.right.wrist);
  const std::string* shoulders[2] = {&setup_.retarget.left.shoulder, &setup_.retarget.right.shoulder};
  for (int a = 0; a < 2; ++a) {
    const int l = model.linkIndex(*shoulders[a]);
    arm_roots_[a] = l >= 0 ? model.links[static_cast<std::size_t>(l)].parent_joint : -1;
  }
}

void SkeletonDriver::lagReport(const controller::Controller& c, SkeletonSnap& s) const {
  for (auto& l : s.lag) l = {};
  if (snap_.frames == 0) return;
  const auto* task = dynamic_cast<const tasks::MultiPointTask*>(c.stack().find(setup_.task));
  if (!task) return;
  const model::RobotModel& m = c.model();
  const auto& rows = c.taskRows();
  int level = -1;
  for (const auto& tr : rows)
    if (tr.task == task) level = tr.level;
  const auto& sol = c.solution();
  auto moves = [&](int link, int joint) {  // `joint` moves `link`
    for (const int j : m.support[static_cast<std::size_t>(link)])
      if (j == joint) return true;
    return false;
  };
  for (int k = 0; k < SkeletonSnap::kTargets; ++k) {
    const int point = task->findPoint(kTargetNames[static_cast<std::size_t>(k)]);
    if (point < 0 || !task->hasTarget(point)) continue;
    LagSnap& lag = s.lag[static_cast<std::size_t>(k)];
    lag.distance = (task->target(point) - task->position(point)).norm();
    if (lag.distance <= kLagDistance) continue;
    const int link = task->points()[static_cast<std::size_t>(point)].link;
    const int root = arm_roots_[k / 2];
    for (const auto& tr : rows) {
      if (tr.level >= level || tr.rows == 0 || tr.level >= static_cast<int>(sol.levels.size())) continue;
      const auto* col = dynamic_cast<const tasks::CollisionAvoidanceTask*>(tr.task);
      const bool limits = dynamic_cast<const tasks::JointLimitTask*>(tr.task) != nullptr;
      if (!col && !limits) continue;
      const solver::Level& lv = c.problem().levels[static_cast<std::size_t>(tr.level)];
      for (const auto& ar : sol.levels[static_cast<std::size_t>(tr.level)].active) {
        const auto r = static_cast<int>(ar.row) - tr.first_row;
        if (r < 0 || r >= tr.rows) continue;
        if (col && r < col->rowCount()) {
          const int pair = col->pairOfRow(r);
          const auto& p = c.collisions().pairs()[static_cast<std::size_t>(pair)];
          const auto& caps = c.collisions().capsules();
          const bool a_in = root >= 0 && moves(caps[static_cast<std::size_t>(p.a)].link, root);
          const bool b_in = root >= 0 && p.b >= 0 && moves(caps[static_cast<std::size_t>(p.b)].link, root);
          if (a_in || b_in) {
            lag.limit = LagSnap::Limit::Collision;
            lag.pair = pair;
            lag.joint = nullptr;
          }
        } else if (limits && lag.limit != LagSnap::Limit::Collision) {
          const Eigen::Index v = lv.unitIndex(ar.row);
          if (v < 0 || v >= m.nq) continue;
          const int joint = m.q_joint[static_cast<std::size_t>(v)];
          if (!moves(link, joint) || (root >= 0 && !moves(link, root)) || !moves(m.joints[static_cast<std::size_t>(joint)].child_link, root))
            continue;  // torso joints move both arms: not this arm's limit
          const double q = c.tickConfiguration()[v];
          const bool upper = ar.side == solver::Side::Upper;
          const bool at_limit = upper ? m.q_upper[v] - q < kLimitMargin : q - m.q_lower[v] < kLimitMargin;
          if (lag.limit == LagSnap::Limit::JointLimit && !at_limit) continue;  // a position limit says more
          lag.limit = at_limit ? LagSnap::Limit::JointLimit : LagSnap::Limit::Velocity;
          lag.joint = m.joints[static_cast<std::size_t>(joint)].name.c_str();
          lag.upper = upper;
        }
      }
    }
  }
}

// 0 (left) or 1 (right) when `link` is an arm's wrist link or below it, else −1.
int SkeletonDriver::armOfLink(const model::RobotModel& model, int link) const {
  for (int l = link; l >= 0;) {
    for (int a = 0; a < 2; ++a)
      if (l == wrist_links_[a]) return a;
    const int j = model.links[static_cast<std::size_t>(l)].parent_joint;
    l = j >= 0 ? model.joints[static_cast<std::size_t>(j)].parent_link : -1;
  }
  return -1;
}

void SkeletonDriver::requireEnabled() const {
  if (!retargeter_) fail("skeleton_disabled", "skeleton teleoperation is disabled for this scenario: " + setup_.disabled_reason);
}

json SkeletonDriver::frame(const protocol::SkeletonFrame& f, double received, double now, controller::Controller& c) {
  requireEnabled();
  const bool named = f.format == "joints";
  const auto format = rt::skeletonFormatFromName(f.format);
  if (!named && !format) fail("invalid_field", "format: unknown skeleton format '" + f.format + "' (" + formatList() + ")");
  rt::AxisConvention axes = named ? rt::AxisConvention{} : rt::defaultAxes(*format);
  bool mirror = false;
  if (!f.source.empty()) {
    const auto it = setup_.sources.find(f.source);
    if (it == setup_.sources.end()) fail("invalid_field", "source: unknown source '" + f.source + "' (configure it in skeleton.sources)");
    if (it->second.has_axes) axes = it->second.axes;
    mirror = it->second.mirror;
  }
  auto* task = dynamic_cast<tasks::MultiPointTask*>(c.stack().find(setup_.task));
  if (!task) fail("unknown_task", "no multi_point task '" + setup_.task + "' on the stack (skeleton.task)");
  const double stamp = f.stamp.value_or(received);
  rt::BodyPose pose;
  try {
    points_.clear();
    for (const auto& p : f.points) points_.emplace_back(p[0], p[1], p[2]);
    pose = named ? rt::fromNamedJoints(f.names, points_, f.confidence, axes, mirror, stamp)
                 : rt::fromKeypoints(*format, points_, f.confidence, axes, mirror, stamp);
  } catch (const std::invalid_argument& e) {
    fail("invalid_field", e.what());
  }

  const rt::RetargetOutput& out = retargeter_->update(pose, setup_.relative_to_current ? c.kinematics() : home_kin_);
  last_pose_ = pose;
  last_received_ = received;

  // Honest ack: a target counts when this frame computed it; held targets stay on the task (their
  // feed-forward velocity cleared), dropped ones leave it.
  int applied = 0;
  json set = json::array(), held = json::array(), dropped = json::array();
  for (int k = 0; k < SkeletonSnap::kTargets; ++k) {
    const auto ks = static_cast<std::size_t>(k);
    const rt::ArmTargets& arm = out.arms[ks / 2];
    const bool wrist = k % 2 == 1;
    const auto& target = wrist ? arm.wrist : arm.elbow;
    const bool fresh = wrist ? arm.wrist_set : arm.elbow_set;
    const int point = task->findPoint(kTargetNames[ks]);
    if (target && point >= 0) {
      if (task->setTarget(point, *target, fresh ? (wrist ? arm.wrist_velocity : arm.elbow_velocity) : Eigen::Vector3d::Zero())) {
        if (fresh) {
          ++applied;
          set.push_back(kTargetNames[ks]);
        } else {
          held.push_back(kTargetNames[ks]);
        }
      }
    } else if (!target && snap_.has_target[ks]) {
      if (point >= 0) task->clearTarget(point);
      dropped.push_back(kTargetNames[ks]);
    }
    snap_.has_target[ks] = target.has_value();
    if (target) snap_.targets[ks] = *target;
    snap_.clamped[ks] = wrist ? arm.wrist_clamped : arm.elbow_clamped;
  }
  if (!setup_.gaze_task.empty() && out.gaze)
    if (auto* g = dynamic_cast<tasks::GazeTask*>(c.stack().find(setup_.gaze_task))) g->setTarget(*out.gaze);
  if (applied > 0) yieldTasks(c, &out);
  gateEvents(dropped);

  if (applied > 0) ++snap_.frames;
  snap_.stamp = stamp;
  snap_.received = received;
  snap_.applied = now;
  snap_.format = named ? "joints" : rt::toString(*format);
  snap_.source = f.source;
  snap_.torso_valid = out.torso_valid;
  snap_.calibrated = retargeter_->calibrated();
  const rt::OutlierGate& gate = retargeter_->gate();
  json rejected = json::object();
  for (int j = 0; j < rt::kBodyJointCount; ++j) {
    const auto js = static_cast<std::size_t>(j);
    const auto joint = static_cast<rt::BodyJoint>(j);
    const rt::Keypoint& kp = pose.joints[js];
    snap_.keypoints[js] = out.X_WH * kp.p;
    snap_.confidence[js] = kp.confidence;
    snap_.gate[js] = gate.state(joint);
    snap_.rejections[js] = gate.rejections(joint);
    if (gate.rejection(joint) != rt::Rejection::None && gate.state(joint) != rt::KeypointState::Missing)
      rejected[rt::toString(joint)] = rt::toString(gate.rejection(joint));
  }
  snap_.gaze = out.gaze;
  snap_.operator_lengths = {retargeter_->operatorLength(rt::Arm::Left, false), retargeter_->operatorLength(rt::Arm::Left, true),
                            retargeter_->operatorLength(rt::Arm::Right, false), retargeter_->operatorLength(rt::Arm::Right, true)};
  return {{"frame", snap_.frames}, {"applied", applied > 0}, {"torso", out.torso_valid}, {"targets", applied}, {"set", set},
          {"held", held}, {"dropped", dropped}, {"rejected", rejected}};
}

// Events on the gate's transitions only (not every frame a point stays rejected).
void SkeletonDriver::gateEvents(const json& dropped_targets) {
  const rt::OutlierGate& gate = retargeter_->gate();
  json rejected = json::object(), dropped = json::array(), recovered = json::array();
  for (int j = 0; j < rt::kBodyJointCount; ++j) {
    const auto joint = static_cast<rt::BodyJoint>(j);
    const rt::KeypointState before = gate_before_[static_cast<std::size_t>(j)], now = gate.state(joint);
    gate_before_[static_cast<std::size_t>(j)] = now;
    if (now == rt::KeypointState::Held && before != rt::KeypointState::Held)
      rejected[rt::toString(joint)] = rt::toString(gate.rejection(joint));
    if (now == rt::KeypointState::Dropped && before != rt::KeypointState::Dropped) dropped.push_back(rt::toString(joint));
    if (now == rt::KeypointState::Ok && (before == rt::KeypointState::Held || before == rt::KeypointState::Dropped))
      recovered.push_back(rt::toString(joint));
  }
  if (!rejected.empty()) events_.push_back({{"event", "skeleton_rejected"}, {"joints", rejected}});
  if (!dropped.empty() || !dropped_targets.empty())
    events_.push_back({{"event", "skeleton_dropped"}, {"joints", dropped}, {"targets", dropped_targets}});
  if (!recovered.empty()) events_.push_back({{"event", "skeleton_recovered"}, {"joints", recovered}});
}

std::vector<json> SkeletonDriver::takeEvents() {
  std::vector<json> e;
  e.swap(events_);
  return e;
}

bool SkeletonDriver::yields(const std::string& task) const {
  for (const auto& name : setup_.yield)
    if (name == task) return true;
  return false;
}

void SkeletonDriver::yieldTasks(controller::Controller& c, const rt::RetargetOutput* out) const {
  // Holding a hand task where the hand is at every frame would drag the hand behind the moving
  // wrist (the wrist joints are free of the skeleton's points): over a wave or a circle the
  // forearm roll and the wrist winds up to its limits. A target in line with the forearm agrees
  // with the skeleton's targets instead.
  for (const auto& name : setup_.yield) {
    auto* f = dynamic_cast<tasks::FrameTask*>(c.stack().find(name));
    if (!f) continue;
    const int arm = out && f->mode() == tasks::FrameTask::Mode::Position ? armOfLink(c.model(), f->link()) : -1;
    const rt::ArmTargets* t = arm >= 0 ? &out->arms[static_cast<std::size_t>(arm)] : nullptr;
    if (!t || !t->wrist || !t->elbow || (*t->wrist - *t->elbow).norm() < 1e-3) {
      f->holdCurrent(c.kinematics());
      continue;
    }
    const auto& X = home_kin_.X_WL;
    const Eigen::Vector3d p_hand = X[static_cast<std::size_t>(f->link())] * f->frameInLink().translation();
    const double hand = (p_hand - X[static_cast<std::size_t>(wrist_links_[arm])].translation()).norm();
    f->setTargetPosition(*t->wrist + hand * (*t->wrist - *t->elbow).normalized(), t->wrist_velocity);
  }
}

json SkeletonDriver::calibrate(const std::string& mode, double now) {
  requireEnabled();
  if (mode == "median") {
    retargeter_->reset();
    tpose_.reset();
    return {{"calibrated", false}};
  }
  if (!last_pose_ || now - last_received_ > 2.0)
    fail("invalid_argument", "t_pose calibration needs a skeleton frame of the last 2 s (stand in a T-pose and stream)");
  try {
    retargeter_->calibrateTPose(*last_pose_);
  } catch (const std::invalid_argument& e) {
    fail("invalid_argument", e.what());
  }
  tpose_ = last_pose_;
  snap_.calibrated = true;
  return {{"calibrated", true},
          {"lengths", {{"left_upper", retargeter_->operatorLength(rt::Arm::Left, false)},
                       {"left_fore", retargeter_->operatorLength(rt::Arm::Left, true)},
                       {"right_upper", retargeter_->operatorLength(rt::Arm::Right, false)},
                       {"right_fore", retargeter_->operatorLength(rt::Arm::Right, true)}}}};
}

json SkeletonDriver::configure(const json& params, const model::RobotModel& model) {
  scenario::SkeletonSetup next;
  std::unique_ptr<rt::Retargeter> r;
  try {
    next = scenario::parseSkeletonSetup(params, setup_, "params");
    if (next.enabled) {
      r = std::make_unique<rt::Retargeter>(model, next.retarget);
      if (tpose_) r->calibrateTPose(*tpose_);
    }
  } catch (const std::invalid_argument& e) {
    fail("invalid_argument", e.what());
  }
  setup_ = std::move(next);
  retargeter_ = std::move(r);
  resolveArmLinks(model);
  return {{"skeleton", scenario::toJson(setup_)}};
}

void SkeletonDriver::clear(controller::Controller& c) {
  if (auto* task = dynamic_cast<tasks::MultiPointTask*>(c.stack().find(setup_.task)))
    for (const char* name : kTargetNames)
      if (const int p = task->findPoint(name); p >= 0) task->clearTarget(p);
  yieldTasks(c, nullptr);
  if (retargeter_) {
    const bool calibrated = retargeter_->calibrated();
    retargeter_->reset();
    if (calibrated && tpose_) retargeter_->calibrateTPose(*tpose_);
  }
  last_pose_.reset();
  gate_before_ = {};
  snap_.frames = 0;
  snap_.has_target = {};
  snap_.gaze.reset();
}

}  // namespace capstack::server
