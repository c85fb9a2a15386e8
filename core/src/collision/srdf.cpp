#include "capstack/collision/srdf.hpp"

#include "capstack/model/robot_model.hpp"

#include <tinyxml2.h>

#include <fstream>
#include <sstream>

namespace capstack::collision {

std::vector<LinkPair> parseSrdfDisabledPairs(const std::string& xml, const std::string& source) {
  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    throw model::ModelError(source + ": malformed XML at line " + std::to_string(doc.ErrorLineNum()));
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) throw model::ModelError(source + ": no <robot> element");
  std::vector<LinkPair> pairs;
  for (const tinyxml2::XMLElement* e = robot->FirstChildElement("disable_collisions"); e != nullptr;
       e = e->NextSiblingElement("disable_collisions")) {
    const char* l1 = e->Attribute("link1");
    const char* l2 = e->Attribute("link2");
    if (l1 == nullptr || l2 == nullptr)
      throw model::ModelError(source + ": <disable_collisions> at line " + std::to_string(e->GetLineNum()) +
                              " needs link1 and link2");
    pairs.push_back({l1, l2, e->Attribute("reason") != nullptr ? e->Attribute("reason") : ""});
  }
  return pairs;
}

std::vector<LinkPair> loadSrdfDisabledPairs(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw model::ModelError(path + ": cannot open file");
  std::stringstream text;
  text << in.rdbuf();
  return parseSrdfDisabledPairs(text.str(), path);
}

}  // namespace capstack::collision
