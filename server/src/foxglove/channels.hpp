#pragma once
// The Foxglove channels capstack-server advertises and the channels a Foxglove client may publish
// on (docs/foxglove.md). Server channels are fixed for the life of the server; their ids are the
// Topic values plus one.

#include <nlohmann/json.hpp>

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string_view>

namespace capstack::foxglove {

// Subprotocol names we accept, in order of preference when a client offers several.
inline constexpr std::array<std::string_view, 2> kSubprotocols{"foxglove.sdk.v1", "foxglove.websocket.v1"};

enum class Topic : std::uint8_t { Scene, Transforms, Distances, Tasks, Timing, Robot, Joints, Events };
inline constexpr std::size_t kTopicCount = 8;

struct ChannelInfo {
  Topic topic;
  std::string_view name;         // the Foxglove topic, e.g. "/capstack/scene"
  std::string_view schema_name;  // e.g. "foxglove.SceneUpdate"
  // Messages kept per subscriber while its connection is busy: 1 = latest value wins; events
  // keep a short queue so a burst is not reduced to its last event.
  std::size_t depth;
};

const std::array<ChannelInfo, kTopicCount>& channels();
inline std::uint32_t channelId(Topic t) { return static_cast<std::uint32_t>(t) + 1; }
std::optional<Topic> topicOfChannel(std::uint64_t channel_id);

// The JSON schema (schemaEncoding "jsonschema") of a server channel's messages.
const nlohmann::json& schema(Topic topic);
// {"op":"advertise","channels":[...]} for every server channel.
std::string advertiseMessage();

// Client-published channels (capability clientPublish, encoding "json"). Each maps a published
// JSON message onto one native command (docs/protocol.md), so the native rules apply unchanged.
struct ClientTopicInfo {
  std::string_view name;
  std::string_view schema_name;
  std::string_view what;  // for the docs and error messages
};
const std::array<ClientTopicInfo, 4>& clientTopics();
bool isClientTopic(std::string_view topic);

}  // namespace capstack::foxglove
