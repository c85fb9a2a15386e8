#pragma once
// The parts of an SRDF capstack reads: <disable_collisions link1 link2 [reason]/>, the named
// poses (<group_state>) and the end effectors' parent links (<end_effector parent_link>).

#include <map>
#include <string>
#include <vector>

namespace capstack::collision {

struct LinkPair {
  std::string link1, link2;
  std::string reason;
};

// Throws model::ModelError naming the file on malformed XML or an element without both links.
std::vector<LinkPair> loadSrdfDisabledPairs(const std::string& path);
std::vector<LinkPair> parseSrdfDisabledPairs(const std::string& xml, const std::string& source = "<string>");

// <group_state name group><joint name value/>...</group_state>, in file order.
struct SrdfGroupState {
  std::string name, group;
  std::map<std::string, double> joints;  // [rad] or [m]; multi-value (planar/floating) joints are skipped
};
struct SrdfSemantics {
  std::vector<SrdfGroupState> group_states;
  std::vector<std::string> end_effector_links;  // <end_effector parent_link>, in file order, unique
};
// Throws model::ModelError naming the file (and line) on malformed XML or a non-numeric value.
SrdfSemantics loadSrdfSemantics(const std::string& path);
SrdfSemantics parseSrdfSemantics(const std::string& xml, const std::string& source = "<string>");

}  // namespace capstack::collision
