#pragma once
// Mapping request targets to files under the web root, safely.

#include <optional>
#include <string>
#include <string_view>

namespace capstack::server {

// The file a GET target names under `root`, or nullopt when it does not exist, is not a regular
// file or would leave the root (.., encoded dots, symlinks pointing outside). Directories map to
// their index.html. The query string is ignored.
std::optional<std::string> resolveStaticPath(const std::string& root, std::string_view target);

std::string_view mimeType(std::string_view path);

}  // namespace capstack::server
