#pragma once
// A message a Foxglove client published on one of the client channels (channels.hpp) → the text
// of the native command it stands for. The native parser (protocol::parseCommand) then checks it
// like any other command and the control loop applies the native operator rules, so a Foxglove
// client can do exactly what a native client can, no more.

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>

namespace capstack::foxglove {

// nullopt (and `error` set) when the payload is not a JSON object of the topic's form.
std::optional<std::string> nativeCommand(std::string_view topic, std::string_view payload, const nlohmann::json& id,
                                         std::string& error);

}  // namespace capstack::foxglove
