#include "loop/skeleton_driver.hpp"

#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/gaze_task.hpp"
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
    : setup_(setup), retargeter_(std::make_unique<rt::Retargeter>(model, setup.retarget)), home_kin_(model) {
  kinematics::forwardKinematics(model, home_kin_, home);
  snap_.source.reserve(64);
  points_.reserve(protocol::kMaxSkeletonPoints);
  resolveArmLinks(model);
}

void SkeletonDriver::resolveArmLinks(const model::RobotModel& model) {
  wrist_links_[0] = model.linkIndex(setup_.retarget.left.wrist);
  wrist_links_[1] = model.linkIndex(setup_.retarget.right.wrist);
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

json SkeletonDriver::frame(const protocol::SkeletonFrame& f, double received, double now, controller::Controller& c) {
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

  int applied = 0;
  for (int k = 0; k < SkeletonSnap::kTargets; ++k) {
    const rt::ArmTargets& arm = out.arms[static_cast<std::size_t>(k / 2)];
    const bool wrist = k % 2 == 1;
    const auto& target = wrist ? arm.wrist : arm.elbow;
    const int point = task->findPoint(kTargetNames[static_cast<std::size_t>(k)]);
    if (target && point >= 0 && task->setTarget(point, *target, wrist ? arm.wrist_velocity : arm.elbow_velocity)) ++applied;
    snap_.has_target[static_cast<std::size_t>(k)] = target.has_value();
    if (target) snap_.targets[static_cast<std::size_t>(k)] = *target;
    snap_.clamped[static_cast<std::size_t>(k)] = wrist && arm.wrist_clamped;
  }
  if (!setup_.gaze_task.empty() && out.gaze)
    if (auto* g = dynamic_cast<tasks::GazeTask*>(c.stack().find(setup_.gaze_task))) g->setTarget(*out.gaze);
  if (applied > 0) yieldTasks(c, &out);

  ++snap_.frames;
  snap_.stamp = stamp;
  snap_.received = received;
  snap_.applied = now;
  snap_.format = named ? "joints" : rt::toString(*format);
  snap_.source = f.source;
  snap_.torso_valid = out.torso_valid;
  snap_.calibrated = retargeter_->calibrated();
  for (int j = 0; j < rt::kBodyJointCount; ++j) {
    const rt::Keypoint& kp = pose.joints[static_cast<std::size_t>(j)];
    snap_.keypoints[static_cast<std::size_t>(j)] = out.X_WH * kp.p;
    snap_.confidence[static_cast<std::size_t>(j)] = kp.confidence;
  }
  snap_.gaze = out.gaze;
  snap_.operator_lengths = {retargeter_->operatorLength(rt::Arm::Left, false), retargeter_->operatorLength(rt::Arm::Left, true),
                            retargeter_->operatorLength(rt::Arm::Right, false), retargeter_->operatorLength(rt::Arm::Right, true)};
  return {{"frame", snap_.frames}, {"torso", out.torso_valid}, {"targets", applied}};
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
    r = std::make_unique<rt::Retargeter>(model, next.retarget);
    if (tpose_) r->calibrateTPose(*tpose_);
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
  const bool calibrated = retargeter_->calibrated();
  retargeter_->reset();
  if (calibrated && tpose_) retargeter_->calibrateTPose(*tpose_);
  last_pose_.reset();
  snap_.frames = 0;
  snap_.has_target = {};
  snap_.gaze.reset();
}

}  // namespace capstack::server
