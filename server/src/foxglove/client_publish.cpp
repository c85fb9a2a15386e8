#include "foxglove/client_publish.hpp"

#include "protocol/command.hpp"

namespace capstack::foxglove {

using nlohmann::json;
namespace protocol = server::protocol;

std::optional<std::string> nativeCommand(std::string_view topic, std::string_view payload, const json& id, std::string& error) {
  // Values nested too deep are discarded while parsing (bounded memory and recursion) and reported.
  bool too_deep = false;
  const json::parser_callback_t limit = [&](int depth, json::parse_event_t, json&) {
    if (depth <= protocol::kMaxDepth) return true;
    too_deep = true;
    return false;
  };
  json message = json::parse(payload, limit, false);
  if (too_deep) {
    error = "JSON nested deeper than " + std::to_string(protocol::kMaxDepth);
    return std::nullopt;
  }
  if (message.is_discarded()) {
    error = "not valid JSON";
    return std::nullopt;
  }
  if (!message.is_object()) {
    error = "expected a JSON object";
    return std::nullopt;
  }
  if (topic == "/capstack/command") {
    // Verbatim, with our id: replies are matched to the channel by it.
  } else if (topic == "/capstack/targets") {
    message["type"] = "set_targets";
  } else if (topic == "/capstack/heartbeat") {
    message = json::object({{"type", "heartbeat"}});
  } else if (topic == "/capstack/estop") {
    const auto it = message.find("engaged");
    if (it != message.end() && !it->is_boolean()) {
      error = "'engaged' must be true or false";
      return std::nullopt;
    }
    const bool engaged = it == message.end() || it->get<bool>();
    message = json::object({{"type", engaged ? "estop" : "release_estop"}});
  } else {
    error = "not a client channel of this server";
    return std::nullopt;
  }
  message["id"] = id;
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

}  // namespace capstack::foxglove
