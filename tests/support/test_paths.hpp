#pragma once
// Where tests find the project's models and the optional ../shared test inputs.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace capstack::test {

inline std::string sourcePath(const std::string& rel) { return std::string(CAPSTACK_SOURCE_DIR) + "/" + rel; }

inline std::string demoUrdf() { return sourcePath("models/reemh/reemh.urdf"); }

// Path of a file under ../shared, or "" when it is absent (the caller then GTEST_SKIPs).
inline std::string sharedPath(const std::string& rel) {
  const std::string p = std::string(CAPSTACK_SHARED_DIR) + "/" + rel;
  return std::filesystem::exists(p) ? p : std::string();
}

}  // namespace capstack::test

// Skips the current test with a clear message when ../shared/<rel> is absent.
#define CAPSTACK_REQUIRE_SHARED(var, rel)                                                          \
  const std::string var = ::capstack::test::sharedPath(rel);                                     \
  if (var.empty()) GTEST_SKIP() << "../shared/" << (rel) << " is absent (shared test inputs not checked out); skipping"
