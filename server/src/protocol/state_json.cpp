#include "protocol/state_json.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace capstack::server::protocol {
namespace {

// A small append-only JSON writer: the state frame is all numbers, and this is several times
// faster than building a DOM for it.
class Writer {
 public:
  explicit Writer(std::string& out) : out_(out) {}
  void raw(std::string_view s) { out_.append(s); }
  void key(std::string_view k) {
    after_key_ = false;
    comma();
    string(k);
    out_.push_back(':');
    after_key_ = true;
  }
  void string(std::string_view s) {
    out_.push_back('"');
    for (const char ch : s) {
      const auto c = static_cast<unsigned char>(ch);
      if (c == '"' || c == '\\') {
        out_.push_back('\\');
        out_.push_back(ch);
      } else if (c < 0x20) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", c);
        out_.append(buf);
      } else {
        out_.push_back(ch);
      }
    }
    out_.push_back('"');
  }
  void number(double v) {
    if (!std::isfinite(v)) {
      out_.append("null");
      return;
    }
    char buf[32];
    const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 9);
    out_.append(buf, r.ptr);
  }
  void integer(std::uint64_t v) {
    char buf[24];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    out_.append(buf, r.ptr);
  }
  void boolean(bool b) { out_.append(b ? "true" : "false"); }
  void vec3(const Eigen::Vector3d& v) {
    out_.push_back('[');
    number(v.x());
    out_.push_back(',');
    number(v.y());
    out_.push_back(',');
    number(v.z());
    out_.push_back(']');
  }
  void quat(const Eigen::Quaterniond& q) {
    out_.push_back('[');
    number(q.x());
    out_.push_back(',');
    number(q.y());
    out_.push_back(',');
    number(q.z());
    out_.push_back(',');
    number(q.w());
    out_.push_back(']');
  }
  template <class V>
  void numbers(const V& v) {
    out_.push_back('[');
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      if (i) out_.push_back(',');
      number(v[i]);
    }
    out_.push_back(']');
  }
  void open(char c) {
    if (after_key_) after_key_ = false;
    else comma();
    out_.push_back(c);
    first_ = true;
  }
  void close(char c) {
    out_.push_back(c);
    first_ = false;
    after_key_ = false;
  }
  // Before a scalar or vector value inside an array.
  void item() { comma(); }

 private:
  void comma() {
    if (!first_) out_.push_back(',');
    first_ = false;
  }
  std::string& out_;
  bool first_ = true, after_key_ = false;
};

}  // namespace

const char* statusName(solver::Status s) {
  switch (s) {
    case solver::Status::Solved: return "solved";
    case solver::Status::RowsRejected: return "rows_rejected";
    case solver::Status::MaxIterations: return "max_iterations";
    case solver::Status::InvalidInput: return "invalid_input";
    case solver::Status::NumericalFailure: return "numerical_failure";
  }
  return "unknown";
}

std::string stateFrame(const Snapshot& s, std::uint64_t seq, const std::vector<std::string>& pair_names) {
  std::string out;
  out.reserve(4096 + 160 * s.pairs.size() + 64 * (s.capsules.size() + s.links.size()));
  Writer w(out);
  w.open('{');
  // Keep the type and the timing fields first: the benchmark reads them without parsing.
  w.key("type"); w.string("state");
  w.key("stamp"); { char buf[32]; std::snprintf(buf, sizeof buf, "%.6f", s.stamp); w.raw(buf); }
  w.key("seq"); w.integer(seq);
  w.key("tick"); w.integer(s.tick);
  w.key("time"); w.number(s.time);
  w.key("status"); w.string(statusName(s.status));
  w.key("iterations"); w.integer(static_cast<std::uint64_t>(s.iterations));
  w.key("held"); w.boolean(s.held);
  w.key("estop"); w.boolean(s.estop);
  w.key("watchdog"); w.boolean(s.watchdog);
  w.key("operator");
  if (s.operator_session) w.integer(s.operator_session);
  else w.raw("null");
  w.key("stack_version"); w.integer(s.stack_version);
  w.key("q"); w.numbers(s.q);
  w.key("qdot"); w.numbers(s.qdot);
  w.key("q_commanded"); w.numbers(s.q_commanded);
  w.key("robot");
  w.open('{');
  w.key("measured"); w.boolean(s.measured);
  w.key("fault");
  if (s.robot_fault) w.string(s.robot_fault);
  else w.raw("null");
  w.key("tracking_error");
  if (s.measured) w.number(s.tracking_error);
  else w.raw("null");
  w.key("tracking");
  if (s.measured) w.numbers(s.tracking);
  else w.raw("null");
  w.key("qdot_measured");
  if (s.has_qdot_measured) w.numbers(s.qdot_measured);
  else w.raw("null");
  w.close('}');
  w.key("capsules");
  w.open('[');
  for (const auto& c : s.capsules) {
    w.item();
    w.numbers(c);
  }
  w.close(']');
  w.key("links");
  w.open('[');
  for (const auto& l : s.links) {
    w.item();
    w.numbers(l);
  }
  w.close(']');
  w.key("pairs");
  w.open('[');
  for (const auto& p : s.pairs) {
    w.open('{');
    w.key("i"); w.integer(static_cast<std::uint64_t>(p.pair));
    w.key("name"); w.string(pair_names[static_cast<std::size_t>(p.pair)]);
    w.key("d"); w.number(p.distance);
    w.key("a"); w.vec3(p.a);
    w.key("b"); w.vec3(p.b);
    w.key("active"); w.boolean(p.active);
    w.close('}');
  }
  w.close(']');
  w.key("culled"); w.integer(s.culled);
  w.key("objects");
  w.open('[');
  for (std::size_t i = 0; i < s.object_count; ++i) {
    const auto& o = s.objects[i];
    w.open('{');
    w.key("name"); w.string(o.name);
    w.key("slot"); w.integer(static_cast<std::uint64_t>(o.slot));
    w.key("shape");
    w.open('{');
    if (o.shape == 0) {
      w.key("type"); w.string("sphere");
      w.key("radius"); w.number(o.dims.x());
    } else if (o.shape == 1) {
      w.key("type"); w.string("box");
      w.key("size"); w.vec3(o.dims);
    } else {
      w.key("type"); w.string("capsule");
      w.key("radius"); w.number(o.dims.x());
      w.key("length"); w.number(o.dims.y());
    }
    w.close('}');
    w.key("position"); w.vec3(o.position);
    w.key("orientation"); w.quat(o.orientation);
    w.key("velocity"); w.vec3(o.velocity);
    w.key("stale"); w.boolean(o.stale);
    w.close('}');
  }
  w.close(']');
  if (!s.cameras.empty()) {
    // Marker perception (docs/markers.md).
    w.key("perception");
    w.open('{');
    w.key("cameras");
    w.open('[');
    for (const auto& c : s.cameras) {
      w.open('{');
      w.key("name"); w.string(c.name);
      w.key("frames"); w.integer(c.frames);
      w.key("stamp"); w.number(c.stamp);
      w.key("width"); w.integer(static_cast<std::uint64_t>(c.width));
      w.key("height"); w.integer(static_cast<std::uint64_t>(c.height));
      w.key("detect_time"); w.number(c.detect_seconds);
      w.key("error");
      if (c.error.empty()) w.raw("null");
      else w.string(c.error);
      w.key("position"); w.vec3(c.position);
      w.key("orientation"); w.quat(c.orientation);
      w.key("tags");
      w.open('[');
      for (std::size_t k = 0; k < c.tag_count; ++k) {
        const auto& t = c.tags[k];
        w.open('{');
        w.key("id"); w.integer(static_cast<std::uint64_t>(t.id));
        w.key("object");
        if (t.object.empty()) w.raw("null");
        else w.string(t.object);
        w.key("corners");
        w.open('[');
        for (std::size_t i = 0; i < 4; ++i) {
          w.item();
          w.raw("[");
          w.number(t.corners[2 * i]);
          w.raw(",");
          w.number(t.corners[2 * i + 1]);
          w.raw("]");
        }
        w.close(']');
        w.key("margin"); w.number(t.margin);
        if (t.has_pose) {
          w.key("position"); w.vec3(t.position);
          w.key("orientation"); w.quat(t.orientation);
          w.key("error"); w.number(t.error);
        }
        w.close('}');
      }
      w.close(']');
      w.close('}');
    }
    w.close(']');
    w.key("objects");
    w.open('[');
    for (const auto& o : s.tracked) {
      w.open('{');
      w.key("name"); w.string(o.name);
      w.key("tag"); w.integer(static_cast<std::uint64_t>(o.tag));
      w.key("role"); w.string(o.role);
      w.key("seen"); w.boolean(o.seen);
      if (o.seen) {
        w.key("camera"); w.string(o.camera);
        w.key("position"); w.vec3(o.position);
        w.key("orientation"); w.quat(o.orientation);
        w.key("velocity"); w.vec3(o.velocity);
        w.key("stale"); w.boolean(o.stale);
        w.key("age"); w.number(s.time - o.last_seen);
        w.key("observations"); w.integer(o.observations);
      }
      w.key("missing_task");
      if (o.missing_task.empty()) w.raw("null");
      else w.string(o.missing_task);
      w.key("suspended_by");
      if (o.suspended_by) w.string(o.suspended_by);
      else w.raw("null");
      w.close('}');
    }
    w.close(']');
    w.key("target_modes");
    w.open('{');
    for (const auto& m : s.target_modes) {
      w.key(m.task);
      w.open('{');
      w.key("mode"); w.string(m.mode);
      w.key("weight");
      if (std::strcmp(m.mode, "blend") == 0) w.number(m.weight);
      else w.raw("null");
      w.key("steered_by");
      if (m.steered_by >= 0 && static_cast<std::size_t>(m.steered_by) < s.tracked.size()) w.string(s.tracked[static_cast<std::size_t>(m.steered_by)].name);
      else w.raw("null");
      w.close('}');
    }
    w.close('}');
    w.close('}');
  }
  w.key("targets");
  w.open('{');
  for (const auto& t : s.tasks) {
    using T = TaskSnap::Target;
    if (t.target == T::None) continue;
    w.key(t.name);
    w.open('{');
    switch (t.target) {
      case T::Position:
        w.key("position"); w.vec3(t.position);
        w.key("current"); w.vec3(t.current);
        break;
      case T::Orientation:
        w.key("orientation"); w.quat(t.orientation);
        w.key("current"); w.vec3(t.current);
        break;
      case T::Pose:
        w.key("position"); w.vec3(t.position);
        w.key("orientation"); w.quat(t.orientation);
        w.key("current"); w.vec3(t.current);
        break;
      case T::Gaze:
        w.key("point"); w.vec3(t.position);
        break;
      case T::MultiPoint:
        w.key("points");
        w.open('{');
        for (std::size_t k = 0; k < t.point_names.size(); ++k) {
          w.key(t.point_names[k]);
          if (t.point_has_target[k]) w.vec3(t.point_targets[k]);
          else w.raw("null");
        }
        w.close('}');
        w.key("current");
        w.open('{');
        for (std::size_t k = 0; k < t.point_names.size(); ++k) {
          w.key(t.point_names[k]);
          w.vec3(t.point_current[k]);
        }
        w.close('}');
        break;
      case T::None: break;
    }
    w.close('}');
  }
  w.close('}');
  if (s.skeleton.frames > 0) {
    const SkeletonSnap& k = s.skeleton;
    static constexpr const char* kTargetNames[SkeletonSnap::kTargets] = {"left_elbow", "left_wrist", "right_elbow", "right_wrist"};
    w.key("skeleton");
    w.open('{');
    w.key("frames"); w.integer(k.frames);
    w.key("stamp"); { char buf[32]; std::snprintf(buf, sizeof buf, "%.6f", k.stamp); w.raw(buf); }
    w.key("received"); { char buf[32]; std::snprintf(buf, sizeof buf, "%.6f", k.received); w.raw(buf); }
    w.key("applied"); { char buf[32]; std::snprintf(buf, sizeof buf, "%.6f", k.applied); w.raw(buf); }
    w.key("format"); w.string(k.format);
    w.key("source");
    if (k.source.empty()) w.raw("null");
    else w.string(k.source);
    w.key("torso"); w.boolean(k.torso_valid);
    w.key("calibrated"); w.boolean(k.calibrated);
    w.key("joints");
    w.open('{');
    for (int j = 0; j < retargeting::kBodyJointCount; ++j) {
      w.key(retargeting::toString(static_cast<retargeting::BodyJoint>(j)));
      if (k.confidence[static_cast<std::size_t>(j)] > 0.0) w.vec3(k.keypoints[static_cast<std::size_t>(j)]);
      else w.raw("null");
    }
    w.close('}');
    w.key("confidence");
    w.open('{');
    for (int j = 0; j < retargeting::kBodyJointCount; ++j) {
      w.key(retargeting::toString(static_cast<retargeting::BodyJoint>(j)));
      w.number(k.confidence[static_cast<std::size_t>(j)]);
    }
    w.close('}');
    w.key("bones");
    w.raw(R"([["left_shoulder","right_shoulder"],["left_shoulder","left_elbow"],["left_elbow","left_wrist"],)"
          R"(["right_shoulder","right_elbow"],["right_elbow","right_wrist"],["left_shoulder","left_hip"],)"
          R"(["right_shoulder","right_hip"],["left_hip","right_hip"],["nose","left_ear"],["nose","right_ear"]])");
    w.key("targets");
    w.open('{');
    for (int t = 0; t < SkeletonSnap::kTargets; ++t) {
      w.key(kTargetNames[t]);
      if (k.has_target[static_cast<std::size_t>(t)]) w.vec3(k.targets[static_cast<std::size_t>(t)]);
      else w.raw("null");
    }
    w.close('}');
    w.key("clamped");
    w.open('{');
    for (int t = 0; t < SkeletonSnap::kTargets; ++t) {
      w.key(kTargetNames[t]);
      w.boolean(k.clamped[static_cast<std::size_t>(t)]);
    }
    w.close('}');
    w.key("gate");
    w.open('{');
    for (int j = 0; j < retargeting::kBodyJointCount; ++j) {
      w.key(retargeting::toString(static_cast<retargeting::BodyJoint>(j)));
      w.string(retargeting::toString(k.gate[static_cast<std::size_t>(j)]));
    }
    w.close('}');
    w.key("rejections");
    w.open('{');
    for (int j = 0; j < retargeting::kBodyJointCount; ++j) {
      w.key(retargeting::toString(static_cast<retargeting::BodyJoint>(j)));
      w.integer(k.rejections[static_cast<std::size_t>(j)]);
    }
    w.close('}');
    w.key("gaze");
    if (k.gaze) w.vec3(*k.gaze);
    else w.raw("null");
    w.key("lag");
    w.open('{');
    for (int t = 0; t < SkeletonSnap::kTargets; ++t) {
      const LagSnap& l = k.lag[static_cast<std::size_t>(t)];
      if (!k.has_target[static_cast<std::size_t>(t)]) continue;
      w.key(kTargetNames[t]);
      w.open('{');
      w.key("distance"); w.number(l.distance);
      w.key("limit");
      switch (l.limit) {
        case LagSnap::Limit::None: w.raw("null"); break;
        case LagSnap::Limit::JointLimit:
        case LagSnap::Limit::Velocity:
          w.open('{');
          w.key("kind"); w.string(l.limit == LagSnap::Limit::JointLimit ? "joint_limit" : "velocity");
          w.key("joint"); w.string(l.joint ? l.joint : "");
          if (l.limit == LagSnap::Limit::JointLimit) {
            w.key("side"); w.string(l.upper ? "upper" : "lower");
          }
          w.close('}');
          break;
        case LagSnap::Limit::Collision:
          w.open('{');
          w.key("kind"); w.string("collision");
          w.key("pair"); w.string(pair_names[static_cast<std::size_t>(l.pair)]);
          w.close('}');
          break;
      }
      w.close('}');
    }
    w.close('}');
    w.key("operator_lengths");
    w.open('{');
    w.key("left_upper"); w.number(k.operator_lengths[0]);
    w.key("left_fore"); w.number(k.operator_lengths[1]);
    w.key("right_upper"); w.number(k.operator_lengths[2]);
    w.key("right_fore"); w.number(k.operator_lengths[3]);
    w.close('}');
    w.close('}');
  }
  w.key("levels");
  w.open('[');
  for (const auto& l : s.levels) {
    w.open('{');
    w.key("rows"); w.integer(static_cast<std::uint64_t>(l.rows));
    w.key("active"); w.integer(static_cast<std::uint64_t>(l.active));
    w.key("residual"); w.number(l.residual);
    w.key("tasks");
    w.open('[');
    for (int k = 0; k < l.task_count; ++k) {
      const auto& t = s.tasks[static_cast<std::size_t>(l.first_task + k)];
      w.open('{');
      w.key("name"); w.string(t.name);
      w.key("error"); w.number(t.error);
      w.close('}');
    }
    w.close(']');
    w.close('}');
  }
  w.close(']');
  w.key("timing");
  w.open('{');
  w.key("kinematics"); w.number(s.timing.kinematics);
  w.key("distances"); w.number(s.timing.distances);
  w.key("assembly"); w.number(s.timing.assembly);
  w.key("solve"); w.number(s.timing.solve);
  w.key("integrate"); w.number(s.timing.integrate);
  w.key("total"); w.number(s.timing.total);
  w.key("jitter"); w.number(s.jitter);
  w.close('}');
  w.close('}');
  return out;
}

}  // namespace capstack::server::protocol
