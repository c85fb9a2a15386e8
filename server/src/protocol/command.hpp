#pragma once
// The client → server command parser (docs/protocol.md): a pure function from one WebSocket text
// frame to a typed command or an error with a reason. It checks the structure (types, finite
// numbers within range, string lengths, nesting depth, no field a command does not take) but
// knows nothing about the robot: task, pair and object names, task specs and task parameters are
// resolved by the control loop (task specs and parameters by core's task factory, which rejects
// unknown fields too). Fuzzed by tests/fuzz/.

#include <nlohmann/json.hpp>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace capstack::server::protocol {

using Json = nlohmann::json;
using Vec3 = std::array<double, 3>;
using Quat = std::array<double, 4>;  // x, y, z, w

inline constexpr int kProtocolVersion = 1;
inline constexpr double kMaxMagnitude = 1e9;  // larger numbers are rejected as out of range
inline constexpr int kMaxDepth = 16;          // JSON nesting
inline constexpr double kMaxStamp = 1e11;     // a top-level "stamp" (Unix seconds) may exceed kMaxMagnitude

struct Subscribe {
  bool state = true;
  bool events = true;
  double rate = 0.0;  // Hz; 0 = the server's stream rate
};
struct Heartbeat {};
struct TakeOperator {
  std::string token;
};
struct ReleaseOperator {};
// One task's new target. Exactly one of the three forms, matching the task type.
struct TargetUpdate {
  std::string task;
  Json frame;   // {position?, orientation?, velocity?, angular_velocity?} for position/orientation/pose
  Json point;   // [x, y, z] for gaze
  Json points;  // {point: [x, y, z] | null} for multi_point
};
struct SetTargets {
  std::vector<TargetUpdate> targets;
};
struct PushTask {
  Json spec;
};
struct PopTask {};
struct InsertTask {
  Json spec;
  int level = 0;
  bool share = false;
};
struct RemoveTask {
  std::string name;
};
struct MoveTask {
  std::string name;
  int level = 0;
  bool share = false;
};
struct UpdateTask {
  std::string name;
  Json params;
};
// update_pair and enable_pair / disable_pair (params = {"enabled": bool}).
struct UpdatePair {
  std::string a, b;
  Json params;
};
struct SetObject {
  std::string name;
  Json shape;  // null: keep the object's shape (a sphere of 5 cm for a new one)
  Vec3 position{};
  std::optional<Quat> orientation;
  Vec3 velocity{};
  double ttl = 0.0;  // seconds until the object is reported stale; 0 = the server default
};
struct RemoveObject {
  std::string name;
};
// Who steers a task an object of the perception map names (docs/markers.md, "Object or operator").
struct SetTargetMode {
  std::string task;
  std::string mode;              // "object", "operator" or "blend"
  std::optional<double> weight;  // blend only, in [0, 1]; absent: the task's current weight
};
// One body-tracker frame (docs/protocol.md, skeleton_frame). The parser checks the structure;
// the format's keypoint count and joint names are checked by the control loop (core retargeting).
struct SkeletonFrame {
  std::string format;              // mediapipe_pose, coco17, body25, kinect_v2 or joints
  std::vector<Vec3> points;        // keypoints in the format's order, or the named joints' points
  std::vector<std::string> names;  // format "joints": one name per point
  std::vector<double> confidence;  // one per point in [0, 1]; empty: all 1
  std::optional<double> stamp;     // capture time [Unix s]; absent: the arrival time
  std::string source;              // a source of the scenario's skeleton.sources; empty: format defaults
};
struct SkeletonCalibrate {
  std::string mode;  // "t_pose" (from the latest frame) or "median" (back to running medians)
};
struct SkeletonConfig {
  Json params;  // the scenario's skeleton section fields
};
struct SkeletonClear {};
struct EStop {};
struct ReleaseEStop {};
struct Reset {};
struct SetJointPositions {
  Json positions;  // [q0, ..., q(n-1)] or {joint: value}
};
// A hand's gripper: 0 open … 1 closed (docs/protocol.md, gripper). The scenario's grippers section
// maps the hand task to joints; without one the command is an event for a driver or client.
struct Gripper {
  std::string task;
  double value = 0.0;
};

using Command = std::variant<Subscribe, Heartbeat, TakeOperator, ReleaseOperator, SetTargets, PushTask, PopTask,
                             InsertTask, RemoveTask, MoveTask, UpdateTask, UpdatePair, SetObject, RemoveObject,
                             SetTargetMode, SkeletonFrame, SkeletonCalibrate, SkeletonConfig, SkeletonClear, EStop, ReleaseEStop,
                             Reset, SetJointPositions, Gripper>;

struct Message {
  Json id;           // the client's id (string or integer), null when absent
  std::string type;  // e.g. "push_task"
  Command command;
  double received = 0.0;                    // arrival time [Unix s], set by the session
  std::shared_ptr<const std::string> raw;   // the frame's text, set by the session when recording
};

struct ParseError {
  Json id;           // null when it could not be read
  std::string type;  // "" when it could not be read
  std::string code;  // parse_error, invalid_message, unknown_type, invalid_field, out_of_range, too_deep
  std::string message;
};

using ParseResult = std::variant<Message, ParseError>;

ParseResult parseCommand(std::string_view text);

// Commands that need the operator role: all but subscribe, take/release operator and estop.
// heartbeat needs it too: it renews the operator's lease.
bool needsOperator(const Command& c);

// Input-stream commands a recording keeps (skeleton frames and calibration, targets, objects).
bool isRecorded(const Command& c);

inline constexpr std::size_t kMaxSkeletonPoints = 64;

}  // namespace capstack::server::protocol
