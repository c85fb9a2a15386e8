#include "foxglove/channels.hpp"

#include <algorithm>
#include <initializer_list>

namespace capstack::foxglove {
namespace {

using nlohmann::json;

// JSON-schema building blocks for the Foxglove message types we send (the field names of the
// Foxglove schemas, https://docs.foxglove.dev/docs/visualization/message-schemas).
json number() { return {{"type", "number"}}; }
json integer() { return {{"type", "integer"}}; }
json boolean() { return {{"type", "boolean"}}; }
json string() { return {{"type", "string"}}; }
json array(json items) { return {{"type", "array"}, {"items", std::move(items)}}; }
// Every property is required unless listed in `optional` (those are left out of a message when
// they have no value, rather than sent as null). Only single string types: viewers derive their
// message definitions from these schemas and need not understand type unions.
json object(std::string_view title, json properties, std::initializer_list<std::string_view> optional = {}) {
  json required = json::array();
  for (const auto& [k, v] : properties.items())
    if (std::find(optional.begin(), optional.end(), k) == optional.end()) required.push_back(k);
  json o{{"type", "object"}, {"properties", std::move(properties)}, {"required", std::move(required)}};
  if (!title.empty()) o["title"] = title;
  return o;
}
json xyz(std::string_view title) { return object(title, {{"x", number()}, {"y", number()}, {"z", number()}}); }
json quaternion() { return object("foxglove.Quaternion", {{"x", number()}, {"y", number()}, {"z", number()}, {"w", number()}}); }
json pose() { return object("foxglove.Pose", {{"position", xyz("foxglove.Vector3")}, {"orientation", quaternion()}}); }
json color() { return object("foxglove.Color", {{"r", number()}, {"g", number()}, {"b", number()}, {"a", number()}}); }
json time(std::string_view title) { return object(title, {{"sec", integer()}, {"nsec", integer()}}); }

json sceneUpdate() {
  const json sized = object("", {{"pose", pose()}, {"size", xyz("foxglove.Vector3")}, {"color", color()}});
  json cylinder = sized;
  cylinder["title"] = "foxglove.CylinderPrimitive";
  cylinder["properties"]["bottom_scale"] = number();
  cylinder["properties"]["top_scale"] = number();
  cylinder["required"].push_back("bottom_scale");
  cylinder["required"].push_back("top_scale");
  json sphere = sized, cube = sized;
  sphere["title"] = "foxglove.SpherePrimitive";
  cube["title"] = "foxglove.CubePrimitive";
  const json line = object("foxglove.LinePrimitive", {{"type", {{"type", "integer"}, {"enum", {0, 1, 2}}}},
                                                      {"pose", pose()},
                                                      {"thickness", number()},
                                                      {"scale_invariant", boolean()},
                                                      {"points", array(xyz("foxglove.Point3"))},
                                                      {"color", color()},
                                                      {"colors", array(color())},
                                                      {"indices", array(integer())}});
  const json arrow = object("foxglove.ArrowPrimitive", {{"pose", pose()},
                                                        {"shaft_length", number()},
                                                        {"shaft_diameter", number()},
                                                        {"head_length", number()},
                                                        {"head_diameter", number()},
                                                        {"color", color()}});
  const json text = object("foxglove.TextPrimitive", {{"pose", pose()},
                                                      {"billboard", boolean()},
                                                      {"font_size", number()},
                                                      {"scale_invariant", boolean()},
                                                      {"color", color()},
                                                      {"text", string()}});
  const json triangles = object("foxglove.TriangleListPrimitive", {{"pose", pose()},
                                                                 {"points", array(xyz("foxglove.Point3"))},
                                                                 {"color", color()},
                                                                 {"colors", array(color())},
                                                                 {"indices", array(integer())}});
  const json model = object("foxglove.ModelPrimitive", {{"pose", pose()},
                                                        {"scale", xyz("foxglove.Vector3")},
                                                        {"color", color()},
                                                        {"override_color", boolean()},
                                                        {"url", string()},
                                                        {"media_type", string()},
                                                        {"data", string()}});
  const json entity = object("foxglove.SceneEntity",
                             {{"timestamp", time("time")},
                              {"frame_id", string()},
                              {"id", string()},
                              {"lifetime", time("duration")},
                              {"frame_locked", boolean()},
                              {"metadata", array(object("foxglove.KeyValuePair", {{"key", string()}, {"value", string()}}))},
                              {"arrows", array(arrow)},
                              {"cubes", array(cube)},
                              {"spheres", array(sphere)},
                              {"cylinders", array(cylinder)},
                              {"lines", array(line)},
                              {"triangles", array(triangles)},
                              {"texts", array(text)},
                              {"models", array(model)}});
  const json deletion = object("foxglove.SceneEntityDeletion",
                               {{"timestamp", time("time")}, {"type", {{"type", "integer"}, {"enum", {0, 1}}}}, {"id", string()}});
  return object("foxglove.SceneUpdate", {{"deletions", array(deletion)}, {"entities", array(entity)}});
}

json frameTransforms() {
  const json transform = object("foxglove.FrameTransform", {{"timestamp", time("time")},
                                                            {"parent_frame_id", string()},
                                                            {"child_frame_id", string()},
                                                            {"translation", xyz("foxglove.Vector3")},
                                                            {"rotation", quaternion()}});
  return object("foxglove.FrameTransforms", {{"transforms", array(transform)}});
}

json distances() {
  const json pair = object("", {{"name", string()}, {"distance", number()}, {"d_s", number()}, {"d_i", number()}, {"active", boolean()}});
  return object("capstack.Distances",
                {{"tick", integer()}, {"min_distance", number()}, {"min_pair", string()}, {"culled", integer()}, {"pairs", array(pair)}},
                {"min_distance", "min_pair"});
}

json tasks() {
  const json level = object("", {{"level", integer()}, {"rows", integer()}, {"active", integer()}, {"residual", number()}});
  const json task = object("", {{"name", string()}, {"level", integer()}, {"error", number()}});
  return object("capstack.Tasks", {{"tick", integer()},
                                   {"levels", array(level)},
                                   {"tasks", array(task)},
                                   {"errors", {{"type", "object"}, {"additionalProperties", number()}}}});
}

json timing() {
  json p{{"tick", integer()}, {"iterations", integer()}};
  for (const char* k : {"kinematics", "distances", "assembly", "solve", "integrate", "total", "jitter"}) p[k] = number();
  json t = object("capstack.Timing", std::move(p));
  t["description"] = "Durations of the control tick's phases in seconds";
  return t;
}

json robot() {
  return object("capstack.Robot", {{"tick", integer()},
                                   {"time", number()},
                                   {"status", string()},
                                   {"held", boolean()},
                                   {"estop", boolean()},
                                   {"watchdog", boolean()},
                                   {"operator", integer()},
                                   {"stack_version", integer()}},
                {"operator"});
}

json joints() {
  return object("capstack.Joints", {{"tick", integer()}, {"name", array(string())}, {"position", array(number())}, {"velocity", array(number())}});
}

json log() {
  return object("foxglove.Log", {{"timestamp", time("time")},
                                 {"level", {{"type", "integer"}, {"enum", {0, 1, 2, 3, 4, 5}}}},
                                 {"message", string()},
                                 {"name", string()},
                                 {"file", string()},
                                 {"line", integer()}});
}

}  // namespace

const std::array<ChannelInfo, kTopicCount>& channels() {
  static const std::array<ChannelInfo, kTopicCount> table{{
      {Topic::Scene, "/capstack/scene", "foxglove.SceneUpdate", 1},
      {Topic::Transforms, "/tf", "foxglove.FrameTransforms", 1},
      {Topic::Distances, "/capstack/distances", "capstack.Distances", 1},
      {Topic::Tasks, "/capstack/tasks", "capstack.Tasks", 1},
      {Topic::Timing, "/capstack/timing", "capstack.Timing", 1},
      {Topic::Robot, "/capstack/robot", "capstack.Robot", 1},
      {Topic::Joints, "/capstack/joints", "capstack.Joints", 1},
      {Topic::Events, "/capstack/events", "foxglove.Log", 64},
  }};
  return table;
}

std::optional<Topic> topicOfChannel(std::uint64_t channel_id) {
  if (channel_id < 1 || channel_id > kTopicCount) return std::nullopt;
  return static_cast<Topic>(channel_id - 1);
}

const json& schema(Topic topic) {
  static const std::array<json, kTopicCount> schemas{sceneUpdate(), frameTransforms(), distances(), tasks(),
                                                     timing(),      robot(),           joints(),    log()};
  return schemas[static_cast<std::size_t>(topic)];
}

std::string advertiseMessage() {
  json list = json::array();
  for (const auto& c : channels())
    list.push_back({{"id", channelId(c.topic)},
                    {"topic", c.name},
                    {"encoding", "json"},
                    {"schemaName", c.schema_name},
                    {"schemaEncoding", "jsonschema"},
                    {"schema", schema(c.topic).dump()}});
  return json{{"op", "advertise"}, {"channels", list}}.dump();
}

const std::array<ClientTopicInfo, 4>& clientTopics() {
  static const std::array<ClientTopicInfo, 4> table{{
      {"/capstack/command", "capstack.Command", "any native command object, e.g. {\"type\":\"take_operator\",\"token\":\"...\"}"},
      {"/capstack/targets", "capstack.Targets", "the body of set_targets: {\"targets\":{task:{...}}}"},
      {"/capstack/estop", "capstack.EStop", "{\"engaged\":true} (estop, anyone) or {\"engaged\":false} (release_estop, operator)"},
      {"/capstack/heartbeat", "capstack.Heartbeat", "{} renews the operator lease"},
  }};
  return table;
}

bool isClientTopic(std::string_view topic) {
  for (const auto& t : clientTopics())
    if (t.name == topic) return true;
  return false;
}

}  // namespace capstack::foxglove
