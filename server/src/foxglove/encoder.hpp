#pragma once
// Encodes a published snapshot into the JSON messages of the Foxglove channels (channels.hpp):
// each channel at most once per snapshot, and only when some session asks for it. Runs on the
// publisher thread only; the control thread never sees it. Names and parameters that are not in
// the snapshot (capsule and link names, pair thresholds) come from the loop's model document,
// re-read whenever the loop rebuilds it.

#include "foxglove/channels.hpp"
#include "loop/control_loop.hpp"

#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace capstack::foxglove {

using server::SharedText;
using server::Snapshot;

class Encoder {
 public:
  explicit Encoder(server::ControlLoop& loop);

  // A new snapshot: forget the previous one's messages.
  void begin(const Snapshot& snapshot);
  // The message of `topic` for the current snapshot (not Events: those come from the loop).
  SharedText payload(Topic topic);
  std::uint64_t stampNs() const { return stamp_ns_; }

  // An event of the native protocol as a foxglove.Log message.
  static std::string logMessage(const nlohmann::json& event, std::uint64_t stamp_ns);

 private:
  struct PairInfo {
    std::string name;
    double d_s = 0.0, d_i = 0.0;
  };
  void refreshModel();
  std::string scene() const;
  std::string transforms() const;
  std::string distances() const;
  std::string tasks() const;
  std::string timing() const;
  std::string robot() const;
  std::string joints() const;

  server::ControlLoop& loop_;
  SharedText model_doc_;
  std::string world_;  // the root link: the world frame
  std::vector<std::string> capsule_names_, capsule_links_, link_names_, joint_names_;
  std::vector<int> link_parents_;  // index into link_names_, -1 for the root
  std::vector<PairInfo> pairs_;
  const Snapshot* snapshot_ = nullptr;
  std::uint64_t stamp_ns_ = 0;
  std::array<SharedText, kTopicCount> cache_;
};

}  // namespace capstack::foxglove
