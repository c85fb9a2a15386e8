#pragma once
// Serialising a snapshot into the `state` message (docs/protocol.md), once per published frame.

#include "state/snapshot.hpp"

#include <string>
#include <vector>

namespace capstack::server::protocol {

// pair_names: the collision matrix's pair names (they never change).
std::string stateFrame(const Snapshot& s, std::uint64_t seq, const std::vector<std::string>& pair_names);

// The solver status as the protocol names it (docs/protocol.md: "status").
const char* statusName(solver::Status s);

}  // namespace capstack::server::protocol
