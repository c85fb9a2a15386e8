// The control loop's side of marker perception (docs/markers.md): detections from the marker
// worker arrive through the command queue; here, on the control thread, they are moved to the
// world frame, filtered by the object tracker and fed to the object map's roles — obstacles into
// the collision matrix (with their velocity), gaze and grasp targets into their tasks.
#include "loop/control_loop.hpp"

#include "capstack/tasks/frame_task.hpp"
#include "capstack/tasks/gaze_task.hpp"
#include "state/unix_time.hpp"

#include <algorithm>
#include <string_view>

namespace capstack::server {
namespace {

using nlohmann::json;
namespace pc = perception;

constexpr std::size_t kMaxTagsPerFrame = 32;

double seconds(ControlLoop::Clock::time_point t) { return std::chrono::duration<double>(t.time_since_epoch()).count(); }

Eigen::Isometry3d pose(const Eigen::Vector3d& p, const Eigen::Quaterniond& q) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.toRotationMatrix();
  X.translation() = p;
  return X;
}

Eigen::Vector3d v3(const nlohmann::json& j) { return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()}; }

}  // namespace

std::vector<TaskMode> makeTaskModes(const pc::PerceptionConfig& config) {
  std::vector<TaskMode> modes;
  auto add = [&](const std::string& task, std::size_t object) {
    if (task.empty()) return;
    auto it = std::find_if(modes.begin(), modes.end(), [&](const TaskMode& m) { return m.task == task; });
    if (it == modes.end()) {
      TaskMode m;
      m.task = task;
      if (const auto c = config.target_modes.find(task); c != config.target_modes.end()) {
        m.mode = c->second.mode;
        m.weight = c->second.weight;
      }
      modes.push_back(std::move(m));
      it = modes.end() - 1;
    }
    it->objects.push_back(object);
  };
  for (std::size_t i = 0; i < config.objects.size(); ++i) {
    const pc::ObjectSpec& o = config.objects[i];
    if (o.role == pc::Role::Obstacle) continue;
    add(o.reach_task, i);
    add(o.gaze_task, i);
  }
  return modes;
}

void ControlLoop::setPerception(const pc::PerceptionConfig* config) {
  perception_ = config && !config->empty() ? config : nullptr;
  cameras_.clear();
  tracked_.clear();
  tracker_.reset();
  if (perception_) {
    tracker_.emplace(perception_->tracking);
    for (const auto& c : perception_->cameras) {
      CameraSnap cs;
      cs.name = c.name;
      cs.error.reserve(256);
      cs.tags.resize(kMaxTagsPerFrame);
      for (auto& t : cs.tags) t.object.reserve(64);
      cameras_.push_back(std::move(cs));
    }
    for (const auto& o : perception_->objects) {
      TrackedSnap ts;
      ts.name = o.name;
      ts.tag = o.tag;
      ts.role = pc::roleName(o.role);
      ts.camera.reserve(64);
      ts.missing_task.reserve(64);
      tracked_.push_back(std::move(ts));
    }
    task_modes_ = makeTaskModes(*perception_);
    became_stale_.reserve(perception_->objects.size());
    motion_.assign(perception_->objects.size(), pc::ObjectMotion{});
    rejected_.assign(perception_->objects.size(), 0);
  }
  if (!perception_) task_modes_.clear();
  std::vector<TargetModeSnap> modes(task_modes_.size());
  for (std::size_t k = 0; k < modes.size(); ++k) modes[k].task = task_modes_[k].task;
  snapshots_.forEach([&](Snapshot& s) { s.cameras = cameras_; s.tracked = tracked_; s.target_modes = modes; });
  rebuildModelDocument();  // its target_modes
}

void ControlLoop::applyMarkers(const MarkerFrame& f, Clock::time_point now) {
  if (!perception_) return;
  std::size_t ci = 0;
  while (ci < perception_->cameras.size() && perception_->cameras[ci].name != f.camera) ++ci;
  if (ci == perception_->cameras.size()) return;  // the worker only processes configured cameras
  const pc::CameraConfig& camera = perception_->cameras[ci];
  CameraSnap& cs = cameras_[ci];
  cs.frames = f.seq;
  cs.stamp = f.stamp;
  cs.width = f.width;
  cs.height = f.height;
  cs.detect_seconds = f.detect_seconds;
  cs.tag_count = 0;
  if (cs.error != f.error) {
    cs.error = f.error;
    if (!f.error.empty()) event({{"event", "camera_error"}, {"camera", f.camera}, {"code", f.error_code}, {"message", f.error}});
  }
  if (!f.error.empty()) return;
  // A link camera is where the link is now; for frames a few milliseconds old that is close enough.
  const Eigen::Isometry3d X_WC = pc::cameraPose(camera, &controller_->kinematics());
  cs.position = X_WC.translation();
  cs.orientation = Eigen::Quaterniond(X_WC.linear());
  // The frame shows the scene at its capture time: when the stamp is on this machine's clock
  // (latency between 0 and reset_after), the observation is dated back by the latency, so that
  // the prediction between frames starts from when the picture was taken.
  const double latency = unixNow() - f.stamp;
  const double t = seconds(now) - (latency > 0.0 && latency < perception_->tracking.reset_after ? latency : 0.0);
  for (const MarkerTag& tag : f.tags) {
    const pc::ObjectSpec* spec = perception_->objectForTag(tag.id);
    const Eigen::Isometry3d X_WT = X_WC * tag.X_CT;
    if (cs.tag_count < cs.tags.size()) {
      TagSnap& ts = cs.tags[cs.tag_count++];
      ts.id = tag.id;
      ts.object = spec ? spec->name : std::string();
      ts.margin = tag.margin;
      ts.error = tag.error;
      ts.has_pose = tag.has_pose;
      for (std::size_t k = 0; k < 4; ++k) {
        ts.corners[2 * k] = tag.corners[k][0];
        ts.corners[2 * k + 1] = tag.corners[k][1];
      }
      ts.position = X_WT.translation();
      ts.orientation = Eigen::Quaterniond(X_WT.linear());
    }
    if (!tag.has_pose || !spec) continue;
    bool appeared = false;
    const pc::TrackedObject& o = tracker_->observe(spec->name, X_WT * spec->X_TO, t, f.stamp, &appeared);
    const auto i = static_cast<std::size_t>(spec - perception_->objects.data());
    TrackedSnap& tr = tracked_[i];
    const bool was_stale = tr.stale;
    if (o.restarted) motion_[i].valid = false;  // a (re)start places it; later frames are blended in
    tr.camera = f.camera;
    tr.velocity = o.velocity;
    tr.stale = false;
    tr.seen = true;
    tr.last_seen = time_;
    tr.observations = o.observations;
    if (appeared) rejected_[i] = 0;
    if (spec->role == pc::Role::Obstacle) object_meta_[spec->name] = {now, 0.0, false};  // staleness comes from the tracker
    if (appeared) {
      json e{{"event", "object_appeared"}, {"object", spec->name}, {"source", "markers"}, {"camera", f.camera},
             {"tag", tag.id}, {"role", pc::roleName(spec->role)}, {"session", nullptr}};
      if (was_stale) e["was_stale"] = true;
      event(e);
    }
  }
}

// Every tick, for every object seen and not stale: the controller's copy of its motion follows
// the tracker's estimate continuously (perception::followEstimate), and the role writes it.
void ControlLoop::applyRole(std::size_t i) {
  const pc::ObjectSpec& spec = perception_->objects[i];
  TrackedSnap& tr = tracked_[i];
  const pc::ObjectMotion& m = motion_[i];
  auto& c = *controller_;
  auto& stack = c.stack();
  const char* suspended = nullptr;
  std::string_view missing;
  switch (spec.role) {
    case pc::Role::Obstacle: {
      if (c.collisions().setObject(spec.name, spec.shape, pose(m.position, m.orientation), m.velocity) < 0 && !rejected_[i]) {
        rejected_[i] = 1;
        event({{"event", "object_rejected"}, {"object", spec.name}, {"source", "markers"},
               {"message", "no free object slot (capacity " + std::to_string(c.collisions().objects().size()) + ")"}});
      }
      break;
    }
    case pc::Role::Gaze: {
      auto* g = dynamic_cast<tasks::GazeTask*>(stack.find(spec.gaze_task));
      Eigen::Vector3d p = m.position, v = Eigen::Vector3d::Zero();
      if (!g) missing = spec.gaze_task;
      else if (objectTarget(i, spec.gaze_task, g->target(), p, v, true)) g->setTarget(p);
      break;
    }
    case pc::Role::Grasp: {
      // Ownership: while the skeleton stream owns the arms (first frame until skeleton_clear), a
      // grasp target does not steer a task the skeleton yields, nor the hand's gaze (one unit).
      if (skeleton_.ownsArms() && skeleton_.yields(spec.reach_task)) {
        suspended = "skeleton";
        break;
      }
      auto* reach = dynamic_cast<tasks::FrameTask*>(stack.find(spec.reach_task));
      Eigen::Vector3d p = m.position, v = m.velocity;
      if (!reach || reach->mode() == tasks::FrameTask::Mode::Orientation) missing = spec.reach_task;
      else if (objectTarget(i, spec.reach_task, reach->targetPosition(), p, v, true)) reach->setTargetPosition(p, v);
      if (!spec.gaze_task.empty()) {
        auto* g = dynamic_cast<tasks::GazeTask*>(stack.find(spec.gaze_task));
        p = m.position, v.setZero();
        if (!g) {
          if (missing.empty()) missing = spec.gaze_task;
        } else if (objectTarget(i, spec.gaze_task, g->target(), p, v, true)) {
          g->setTarget(p);
        }
      }
      break;
    }
  }
  if (suspended != tr.suspended_by) {
    tr.suspended_by = suspended;
    event({{"event", suspended ? "object_suspended" : "object_resumed"}, {"object", spec.name}, {"task", spec.reach_task},
           {"by", suspended ? json(suspended) : json(nullptr)}});
  }
  if (missing != tr.missing_task) {
    tr.missing_task = missing;  // within the reserved capacity: task names are short
    if (!missing.empty())
      event({{"event", "object_task_missing"}, {"object", spec.name}, {"task", tr.missing_task},
             {"message", "the object map's task '" + tr.missing_task + "' is not a matching task on the stack"}});
  }
}

void ControlLoop::checkTracked(Clock::time_point now) {
  if (!tracker_) return;
  const double t = seconds(now);
  auto& cm = controller_->collisions();
  became_stale_.clear();
  tracker_->update(t, became_stale_);
  for (const std::string& name : became_stale_) {
    std::size_t i = 0;
    while (i < perception_->objects.size() && perception_->objects[i].name != name) ++i;
    if (i == perception_->objects.size()) continue;
    const pc::ObjectSpec& spec = perception_->objects[i];
    TrackedSnap& tr = tracked_[i];
    pc::ObjectMotion& m = motion_[i];
    tr.stale = true;
    tr.velocity.setZero();
    m.velocity.setZero();  // stops where the controller has it
    json e{{"event", "object_stale"}, {"object", name}, {"source", "markers"}, {"role", pc::roleName(spec.role)}};
    if (spec.role == pc::Role::Obstacle && cm.findObject(name) >= 0) {
      if (perception_->tracking.keep_stale) {
        cm.setObject(name, spec.shape, pose(m.position, m.orientation), Eigen::Vector3d::Zero());
        object_meta_[name].stale = true;
        e["kept"] = true;
      } else {
        cm.removeObject(name);
        object_meta_.erase(name);
        e["kept"] = false;
        event({{"event", "object_removed"}, {"object", name}, {"source", "markers"}, {"reason", "stale"}, {"session", nullptr}});
      }
    } else if (spec.role == pc::Role::Grasp && !tr.suspended_by) {
      // The reach target stays where the object was, without feed-forward (by the task's mode).
      if (auto* reach = dynamic_cast<tasks::FrameTask*>(controller_->stack().find(spec.reach_task)))
        if (reach->mode() != tasks::FrameTask::Mode::Orientation) {
          Eigen::Vector3d p = m.position, v = Eigen::Vector3d::Zero();
          if (objectTarget(i, spec.reach_task, reach->targetPosition(), p, v, false)) reach->setTargetPosition(p, v);
        }
    }
    event(e);
  }
  // Between camera frames an object moves on with its estimated velocity, and a frame's
  // correction is blended in over tracking.blend: the collision task sees a continuous motion
  // that agrees with its velocity term (a jump of the obstacle towards the arm is a violation of
  // d_s the velocity damper cannot prevent), and the targets move smoothly.
  for (TaskMode& tm : task_modes_) tm.steered_by = -1;
  for (std::size_t i = 0; i < perception_->objects.size(); ++i) {
    TrackedSnap& tr = tracked_[i];
    if (!tr.seen || tr.stale) continue;
    const pc::TrackedObject* o = tracker_->find(perception_->objects[i].name);
    if (!o) continue;
    pc::followEstimate(motion_[i], *o, t, period_, perception_->tracking);
    tr.position = motion_[i].position;
    tr.orientation = motion_[i].orientation;
    applyRole(i);
  }
  // Who steers each task, when it changes: an object taking a task over is never silent.
  for (TaskMode& tm : task_modes_) {
    if (tm.steered_by == tm.reported) continue;
    tm.reported = tm.steered_by;
    event({{"event", "target_steering"}, {"task", tm.task}, {"mode", pc::targetModeName(tm.mode)},
           {"object", tm.steered_by >= 0 ? json(perception_->objects[static_cast<std::size_t>(tm.steered_by)].name) : json(nullptr)}});
  }
}

// ---------------------------------------------------------------------------------------------
// Object or operator

TaskMode* ControlLoop::taskMode(std::string_view task) {
  for (TaskMode& tm : task_modes_)
    if (tm.task == task) return &tm;
  return nullptr;
}

bool ControlLoop::objectTarget(std::size_t object, std::string_view task, const Eigen::Vector3d& current, Eigen::Vector3d& p,
                               Eigen::Vector3d& v, bool live) {
  TaskMode* tm = taskMode(task);
  if (!tm) return true;
  if (tm->mode == pc::TargetMode::Operator) return false;
  tm->last_object = static_cast<int>(object);
  if (live) tm->steered_by = static_cast<int>(object);
  if (tm->mode == pc::TargetMode::Blend) {
    if (!tm->has_operator) {  // the blend starts from the task's target: no jump
      tm->operator_position = current;
      tm->operator_velocity.setZero();
      tm->has_operator = true;
    }
    const Eigen::Vector3d p_object = p, v_object = v;
    blendTarget(*tm, p_object, v_object, p, v);
  }
  return true;
}

void ControlLoop::operatorTargets(const protocol::SetTargets& cmd) {
  for (const auto& t : cmd.targets) {
    TaskMode* tm = taskMode(t.task);
    if (!tm || tm->mode != pc::TargetMode::Blend) continue;
    const json* p = !t.point.is_null() ? &t.point : (t.frame.is_object() && t.frame.contains("position") ? &t.frame["position"] : nullptr);
    if (!p) continue;  // an orientation only: the blend's position part stays
    tm->operator_position = v3(*p);
    tm->operator_velocity = t.frame.is_object() && t.frame.contains("velocity") ? v3(t.frame["velocity"]) : Eigen::Vector3d::Zero();
    tm->has_operator = true;
    if (tm->last_object < 0) continue;  // no object seen yet: the operator's target stands as set
    // Blend it now (a stale object's last position stays in the blend, without its velocity).
    const auto o = static_cast<std::size_t>(tm->last_object);
    Eigen::Vector3d target, velocity;
    blendTarget(*tm, motion_[o].position, tracked_[o].stale ? Eigen::Vector3d::Zero() : motion_[o].velocity, target, velocity);
    tasks::Task* task = controller_->stack().find(t.task);
    if (auto* f = dynamic_cast<tasks::FrameTask*>(task)) f->setTargetPosition(target, velocity);
    else if (auto* g = dynamic_cast<tasks::GazeTask*>(task)) g->setTarget(target);
  }
}

json ControlLoop::setTargetMode(const protocol::SetTargetMode& cmd, std::uint64_t session) {
  TaskMode* tm = taskMode(cmd.task);
  const auto mode = pc::targetModeFromName(cmd.mode);  // checked by the parser
  if (!tm || !mode) return nullptr;
  if (*mode == pc::TargetMode::Blend && tm->mode != pc::TargetMode::Blend) tm->has_operator = false;
  tm->mode = *mode;
  if (cmd.weight) tm->weight = *cmd.weight;
  model_dirty_ = true;
  const json modes = targetModesJson();
  json r{{"task", tm->task}, {"mode", pc::targetModeName(tm->mode)}, {"weight", modes[tm->task]["weight"]},
         {"objects", modes[tm->task]["objects"]}};
  json e = r;
  e["event"] = "target_mode";
  e["session"] = session;
  event(e);
  return r;
}

json ControlLoop::targetModesJson() const {
  json modes = json::object();
  for (const TaskMode& tm : task_modes_) {
    json objects = json::array();
    for (const std::size_t o : tm.objects) objects.push_back(perception_->objects[o].name);
    modes[tm.task] = {{"mode", pc::targetModeName(tm.mode)},
                      {"weight", tm.mode == pc::TargetMode::Blend ? json(tm.weight) : json(nullptr)},
                      {"objects", objects}};
  }
  return modes;
}

}  // namespace capstack::server
