#include "protocol/command.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace capstack::server::protocol {
namespace {

// Thrown inside the parser only; turned into a ParseError.
struct Reject {
  std::string code, message;
};

[[noreturn]] void reject(std::string code, std::string message) { throw Reject{std::move(code), std::move(message)}; }

// Nesting depth of the raw text, outside strings, so a deeply nested document never reaches the
// JSON library.
bool tooDeep(std::string_view text) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (c == '{' || c == '[') {
      if (++depth > kMaxDepth) return true;
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
  return false;
}

// Every number anywhere in `j` must be finite and of magnitude at most kMaxMagnitude.
void checkNumbers(const Json& j, const std::string& where) {
  if (j.is_number_float()) {
    const double v = j.get<double>();
    if (!std::isfinite(v) || std::abs(v) > kMaxMagnitude) reject("out_of_range", where + ": number out of range");
  } else if (j.is_number_integer()) {
    if (j.is_number_unsigned()) {
      if (j.get<std::uint64_t>() > static_cast<std::uint64_t>(kMaxMagnitude)) reject("out_of_range", where + ": number out of range");
    } else {
      const auto v = j.get<std::int64_t>();
      if (v > static_cast<std::int64_t>(kMaxMagnitude) || v < -static_cast<std::int64_t>(kMaxMagnitude))
        reject("out_of_range", where + ": number out of range");
    }
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) checkNumbers(j[i], where + "[" + std::to_string(i) + "]");
  } else if (j.is_object()) {
    for (const auto& [k, v] : j.items())
      if (!(k == "stamp" && where == "message")) checkNumbers(v, where + "." + k);  // Unix times exceed 1e9
  }
}

// The fields each command takes besides "id" and "type"; any other field is an error. One row per
// command type: parseCommand looks the type up here before parsing its body.
struct CommandFields {
  std::string_view type;
  std::vector<std::string_view> fields;
};

const std::vector<CommandFields>& commandTable() {
  static const std::vector<CommandFields> table{
      {"subscribe", {"state", "events", "rate"}},
      {"heartbeat", {}},
      {"take_operator", {"token"}},
      {"release_operator", {}},
      {"set_targets", {"targets"}},
      {"push_task", {"task"}},
      {"pop_task", {}},
      {"insert_task", {"task", "level", "share"}},
      {"remove_task", {"name"}},
      {"move_task", {"name", "level", "share"}},
      {"update_task", {"name", "params"}},
      {"update_pair", {"a", "b", "params"}},
      {"enable_pair", {"a", "b"}},
      {"disable_pair", {"a", "b"}},
      {"set_object", {"name", "shape", "position", "orientation", "velocity", "ttl"}},
      {"remove_object", {"name"}},
      {"set_target_mode", {"task", "mode", "weight"}},
      {"skeleton_frame", {"format", "source", "stamp", "points", "joints", "confidence"}},
      {"skeleton_calibrate", {"mode"}},
      {"skeleton_config", {"params"}},
      {"skeleton_clear", {}},
      {"estop", {}},
      {"release_estop", {}},
      {"reset", {}},
      {"set_joint_positions", {"positions"}},
      {"gripper", {"task", "value"}},
  };
  return table;
}

std::string joined(const std::vector<std::string_view>& names) {
  std::string s;
  for (const auto n : names) s += (s.empty() ? "" : ", ") + std::string(n);
  return s.empty() ? "none" : s;
}

// Rejects any key of `obj` not in `allowed`, naming it by its path (`where` + key).
void onlyFields(const Json& obj, const std::vector<std::string_view>& allowed, const std::string& where) {
  for (const auto& [key, v] : obj.items())
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end())
      reject("invalid_field", where + key + ": unknown field (expected " + joined(allowed) + ")");
}

const Json* field(const Json& obj, const char* key) {
  const auto it = obj.find(key);
  return it == obj.end() ? nullptr : &*it;
}

std::string str(const Json& obj, const char* key, bool required, std::size_t max_len = 256) {
  const Json* f = field(obj, key);
  if (!f) {
    if (required) reject("invalid_field", std::string(key) + ": missing");
    return {};
  }
  if (!f->is_string()) reject("invalid_field", std::string(key) + ": expected a string");
  const auto& s = f->get_ref<const std::string&>();
  if (s.empty() && required) reject("invalid_field", std::string(key) + ": must not be empty");
  if (s.size() > max_len) reject("invalid_field", std::string(key) + ": longer than " + std::to_string(max_len) + " characters");
  return s;
}

double num(const Json& j, const std::string& where) {
  if (!j.is_number()) reject("invalid_field", where + ": expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v) || std::abs(v) > kMaxMagnitude) reject("out_of_range", where + ": number out of range");
  return v;
}

std::optional<double> optNum(const Json& obj, const char* key) {
  const Json* f = field(obj, key);
  if (!f) return std::nullopt;
  return num(*f, key);
}

bool optBool(const Json& obj, const char* key, bool fallback) {
  const Json* f = field(obj, key);
  if (!f) return fallback;
  if (!f->is_boolean()) reject("invalid_field", std::string(key) + ": expected true or false");
  return f->get<bool>();
}

int level(const Json& obj, const char* key) {
  const Json* f = field(obj, key);
  if (!f) reject("invalid_field", std::string(key) + ": missing");
  if (!f->is_number_integer()) reject("invalid_field", std::string(key) + ": expected an integer");
  if (f->is_number_unsigned() ? f->get<std::uint64_t>() > 10000 : (f->get<std::int64_t>() < 0 || f->get<std::int64_t>() > 10000))
    reject("out_of_range", std::string(key) + ": must be in [0, 10000]");
  return static_cast<int>(f->get<std::int64_t>());
}

template <std::size_t N>
std::array<double, N> vec(const Json& j, const std::string& where) {
  if (!j.is_array() || j.size() != N) reject("invalid_field", where + ": expected an array of " + std::to_string(N) + " numbers");
  std::array<double, N> v{};
  for (std::size_t i = 0; i < N; ++i) v[i] = num(j[i], where + "[" + std::to_string(i) + "]");
  return v;
}

Quat quaternion(const Json& j, const std::string& where) {
  const Quat q = vec<4>(j, where);
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (!(n > 1e-9)) reject("out_of_range", where + ": zero quaternion");
  return q;
}

const Json& object(const Json& obj, const char* key) {
  const Json* f = field(obj, key);
  if (!f) reject("invalid_field", std::string(key) + ": missing");
  if (!f->is_object()) reject("invalid_field", std::string(key) + ": expected an object");
  return *f;
}

TargetUpdate target(const std::string& task, const Json& body) {
  const std::string w = "targets." + task;
  if (task.empty() || task.size() > 256) reject("invalid_field", "targets: bad task name");
  if (!body.is_object()) reject("invalid_field", w + ": expected an object");
  TargetUpdate t;
  t.task = task;
  int forms = 0;
  if (const Json* p = field(body, "point")) {
    vec<3>(*p, w + ".point");
    t.point = *p;
    ++forms;
  }
  if (const Json* p = field(body, "points")) {
    if (!p->is_object() || p->empty()) reject("invalid_field", w + ".points: expected {point: [x, y, z] | null}");
    for (const auto& [name, v] : p->items())
      if (!v.is_null()) vec<3>(v, w + ".points." + name);
    t.points = *p;
    ++forms;
  }
  Json frame = Json::object();
  for (const char* key : {"position", "velocity", "angular_velocity"})
    if (const Json* p = field(body, key)) {
      vec<3>(*p, w + "." + key);
      frame[key] = *p;
    }
  if (const Json* p = field(body, "orientation")) {
    quaternion(*p, w + ".orientation");
    frame["orientation"] = *p;
  }
  if (!frame.empty()) {
    t.frame = std::move(frame);
    ++forms;
  }
  for (const auto& [key, v] : body.items())
    if (key != "point" && key != "points" && key != "position" && key != "velocity" && key != "angular_velocity" &&
        key != "orientation")
      reject("invalid_field", w + "." + key + ": unknown field");
  if (forms != 1) reject("invalid_field", w + ": give frame fields (position, orientation, ...), a point or points");
  return t;
}

double confidenceValue(const Json& j, const std::string& where) {
  const double c = num(j, where);
  if (c < 0.0 || c > 1.0) reject("out_of_range", where + ": confidence must be in [0, 1]");
  return c;
}

SkeletonFrame skeletonFrame(const Json& m) {
  SkeletonFrame f;
  f.format = str(m, "format", true, 32);
  f.source = str(m, "source", false, 64);
  if (const Json* t = field(m, "stamp")) {
    if (!t->is_number()) reject("invalid_field", "stamp: expected a number (capture time, Unix seconds)");
    const double v = t->get<double>();
    if (!std::isfinite(v) || v < 0.0 || v > kMaxStamp) reject("out_of_range", "stamp: must be in [0, 1e11] (Unix seconds)");
    f.stamp = v;
  }
  const Json* conf = field(m, "confidence");
  if (f.format == "joints") {
    if (field(m, "points")) reject("invalid_field", "points: format \"joints\" takes \"joints\": {name: [x, y, z]}");
    const Json& joints = object(m, "joints");
    if (joints.empty() || joints.size() > kMaxSkeletonPoints)
      reject("invalid_field", "joints: between 1 and " + std::to_string(kMaxSkeletonPoints) + " joints");
    if (conf && !conf->is_object()) reject("invalid_field", "confidence: expected {joint: confidence} for format \"joints\"");
    for (const auto& [name, v] : joints.items()) {
      if (name.size() > 64) reject("invalid_field", "joints: joint name longer than 64 characters");
      f.names.push_back(name);
      f.points.push_back(vec<3>(v, "joints." + name));
      if (conf) {
        const Json* c = field(*conf, name.c_str());
        f.confidence.push_back(c ? confidenceValue(*c, "confidence." + name) : 1.0);
      }
    }
    if (conf)
      for (const auto& [name, v] : conf->items())
        if (!joints.contains(name)) reject("invalid_field", "confidence." + name + ": no such joint in \"joints\"");
    return f;
  }
  if (field(m, "joints")) reject("invalid_field", "joints: only for format \"joints\" (this frame is " + f.format + ")");
  const Json* pts = field(m, "points");
  if (!pts || !pts->is_array() || pts->empty() || pts->size() > kMaxSkeletonPoints)
    reject("invalid_field", "points: expected an array of 1 to " + std::to_string(kMaxSkeletonPoints) + " [x, y, z] keypoints");
  f.points.reserve(pts->size());
  for (std::size_t i = 0; i < pts->size(); ++i) f.points.push_back(vec<3>((*pts)[i], "points[" + std::to_string(i) + "]"));
  if (conf) {
    if (!conf->is_array() || conf->size() != pts->size())
      reject("invalid_field", "confidence: expected one number per point (" + std::to_string(pts->size()) + ")");
    for (std::size_t i = 0; i < conf->size(); ++i) f.confidence.push_back(confidenceValue((*conf)[i], "confidence[" + std::to_string(i) + "]"));
  }
  return f;
}

Command parseBody(const std::string& type, const Json& m) {
  if (type == "subscribe") {
    Subscribe s;
    s.state = optBool(m, "state", true);
    s.events = optBool(m, "events", true);
    if (auto r = optNum(m, "rate")) {
      if (*r < 0.0 || *r > 10000.0) reject("out_of_range", "rate: must be in [0, 10000] Hz");
      s.rate = *r;
    }
    return s;
  }
  if (type == "heartbeat") return Heartbeat{};
  if (type == "take_operator") return TakeOperator{str(m, "token", false)};
  if (type == "release_operator") return ReleaseOperator{};
  if (type == "set_targets") {
    const Json& targets = object(m, "targets");
    if (targets.empty() || targets.size() > 64) reject("invalid_field", "targets: between 1 and 64 tasks");
    SetTargets s;
    for (const auto& [task, body] : targets.items()) s.targets.push_back(target(task, body));
    return s;
  }
  if (type == "push_task") return PushTask{object(m, "task")};
  if (type == "pop_task") return PopTask{};
  if (type == "insert_task") return InsertTask{object(m, "task"), level(m, "level"), optBool(m, "share", false)};
  if (type == "remove_task") return RemoveTask{str(m, "name", true)};
  if (type == "move_task") return MoveTask{str(m, "name", true), level(m, "level"), optBool(m, "share", false)};
  if (type == "update_task") return UpdateTask{str(m, "name", true), object(m, "params")};
  if (type == "update_pair") {
    UpdatePair u{str(m, "a", true), str(m, "b", true), object(m, "params")};
    onlyFields(u.params, {"d_s", "d_i", "epsilon", "enabled"}, "params.");
    return u;
  }
  if (type == "enable_pair" || type == "disable_pair")
    return UpdatePair{str(m, "a", true), str(m, "b", true), Json{{"enabled", type == "enable_pair"}}};
  if (type == "set_object") {
    SetObject o;
    o.name = str(m, "name", true, 64);
    const Json* p = field(m, "position");
    if (!p) reject("invalid_field", "position: missing");
    o.position = vec<3>(*p, "position");
    if (const Json* q = field(m, "orientation")) o.orientation = quaternion(*q, "orientation");
    if (const Json* v = field(m, "velocity")) o.velocity = vec<3>(*v, "velocity");
    if (const Json* s = field(m, "shape")) {
      if (!s->is_object()) reject("invalid_field", "shape: expected an object");
      str(*s, "type", true);
      onlyFields(*s, {"type", "radius", "length", "size"}, "shape.");
      o.shape = *s;
    }
    if (auto ttl = optNum(m, "ttl")) {
      if (*ttl < 0.0) reject("out_of_range", "ttl: must be >= 0");
      o.ttl = *ttl;
    }
    return o;
  }
  if (type == "remove_object") return RemoveObject{str(m, "name", true, 64)};
  if (type == "set_target_mode") {
    SetTargetMode t{str(m, "task", true), str(m, "mode", true, 16), optNum(m, "weight")};
    if (t.mode != "object" && t.mode != "operator" && t.mode != "blend")
      reject("invalid_field", "mode: expected \"object\", \"operator\" or \"blend\"");
    if (t.weight && t.mode != "blend") reject("invalid_field", "weight: only for mode \"blend\"");
    if (t.weight && !(*t.weight >= 0.0 && *t.weight <= 1.0)) reject("out_of_range", "weight: must be in [0, 1] (the object's share)");
    return t;
  }
  if (type == "skeleton_frame") return skeletonFrame(m);
  if (type == "skeleton_calibrate") {
    SkeletonCalibrate c{str(m, "mode", false, 16)};
    if (c.mode.empty()) c.mode = "t_pose";
    if (c.mode != "t_pose" && c.mode != "median") reject("invalid_field", "mode: expected \"t_pose\" or \"median\"");
    return c;
  }
  if (type == "skeleton_config") return SkeletonConfig{object(m, "params")};
  if (type == "skeleton_clear") return SkeletonClear{};
  if (type == "estop") return EStop{};
  if (type == "release_estop") return ReleaseEStop{};
  if (type == "reset") return Reset{};
  if (type == "set_joint_positions") {
    const Json* p = field(m, "positions");
    if (!p || !(p->is_array() || p->is_object()) || p->empty())
      reject("invalid_field", "positions: expected an array of joint values or {joint: value}");
    for (const auto& [k, v] : p->items()) num(v, "positions." + k);
    return SetJointPositions{*p};
  }
  if (type == "gripper") {
    Gripper g{str(m, "task", true), 0.0};
    const Json* v = field(m, "value");
    if (!v) reject("invalid_field", "value: missing (0 open … 1 closed)");
    g.value = num(*v, "value");
    if (g.value < 0.0 || g.value > 1.0) reject("out_of_range", "value: must be in [0, 1] (0 open, 1 closed)");
    return g;
  }
  reject("unknown_type", "unknown command type '" + type + "'");
}

}  // namespace

ParseResult parseCommand(std::string_view text) {
  ParseError err;
  if (tooDeep(text)) {
    err.code = "too_deep";
    err.message = "JSON nested deeper than " + std::to_string(kMaxDepth);
    return err;
  }
  Json m;
  try {
    m = Json::parse(text.begin(), text.end());
  } catch (const Json::exception& e) {
    // Overflowing numbers (1e400) are a parse error for the library; report them as a range error.
    err.code = e.id == 406 ? "out_of_range" : "parse_error";
    err.message = e.what();
    return err;
  }
  if (!m.is_object()) {
    err.code = "invalid_message";
    err.message = "expected a JSON object";
    return err;
  }
  if (const Json* id = field(m, "id")) {
    if ((id->is_string() && id->get_ref<const std::string&>().size() <= 128) || id->is_number_integer()) {
      err.id = *id;
    } else {
      err.code = "invalid_message";
      err.message = "id: expected an integer or a string of at most 128 characters";
      return err;
    }
  }
  const Json* type = field(m, "type");
  if (!type || !type->is_string() || type->get_ref<const std::string&>().size() > 64) {
    err.code = "invalid_message";
    err.message = "type: expected a string";
    return err;
  }
  err.type = type->get<std::string>();
  try {
    const auto& table = commandTable();
    const auto row = std::find_if(table.begin(), table.end(), [&](const CommandFields& c) { return c.type == err.type; });
    if (row == table.end()) {
      std::vector<std::string_view> known;
      for (const auto& c : table) known.push_back(c.type);
      reject("unknown_type", "unknown command type '" + err.type + "' (known: " + joined(known) + ")");
    }
    for (const auto& [key, v] : m.items())
      if (key != "id" && key != "type" && std::find(row->fields.begin(), row->fields.end(), key) == row->fields.end())
        reject("invalid_field", key + ": unknown field (" + err.type + " takes " + joined(row->fields) + ")");
    checkNumbers(m, "message");
    Message msg{err.id, err.type, parseBody(err.type, m), 0.0, nullptr};
    return msg;
  } catch (const Reject& r) {
    err.code = r.code;
    err.message = r.message;
    return err;
  } catch (const Json::exception& e) {  // defensive: a type error in a nested access
    err.code = "invalid_field";
    err.message = e.what();
    return err;
  }
}

bool needsOperator(const Command& c) {
  return !(std::holds_alternative<Subscribe>(c) || std::holds_alternative<TakeOperator>(c) ||
           std::holds_alternative<ReleaseOperator>(c) || std::holds_alternative<EStop>(c));
}

bool isRecorded(const Command& c) {
  return std::holds_alternative<SkeletonFrame>(c) || std::holds_alternative<SkeletonCalibrate>(c) ||
         std::holds_alternative<SetTargets>(c) || std::holds_alternative<SetObject>(c) ||
         std::holds_alternative<RemoveObject>(c) || std::holds_alternative<SetTargetMode>(c);
}

}  // namespace capstack::server::protocol
