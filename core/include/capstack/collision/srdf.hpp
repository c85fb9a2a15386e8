#pragma once
// The part of an SRDF capstack reads: <disable_collisions link1 link2 [reason]/>.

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

}  // namespace capstack::collision
