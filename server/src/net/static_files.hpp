#pragma once
// Mapping request targets to files under the web root, safely.

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace capstack::server {

// The file a GET target names under `root`, or nullopt when it does not exist, is not a regular
// file or would leave the root (.., encoded dots, symlinks pointing outside). Directories map to
// their index.html. The query string is ignored.
std::optional<std::string> resolveStaticPath(const std::string& root, std::string_view target);

std::string_view mimeType(std::string_view path);

// The files the dashboard cannot run without that are missing under `root` (relative paths): its
// page and script, and the npm modules its import map (web/index.html) and web/src/scene.js load.
// Empty when the dashboard is complete.
std::vector<std::string> missingDashboardAssets(const std::string& root);

// What to run to fetch the missing npm modules of the dashboard under `root`.
std::string dashboardPrepareCommand(const std::string& root);

}  // namespace capstack::server
