#include "capstack/collision/srdf.hpp"

#include "capstack/model/robot_model.hpp"

#include <tinyxml2.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace capstack::collision {
namespace {

std::string readFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw model::ModelError(path + ": cannot open file");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

const tinyxml2::XMLElement* robotElement(tinyxml2::XMLDocument& doc, const std::string& xml, const std::string& source) {
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS)
    throw model::ModelError(source + ": malformed XML at line " + std::to_string(doc.ErrorLineNum()));
  const tinyxml2::XMLElement* robot = doc.FirstChildElement("robot");
  if (robot == nullptr) throw model::ModelError(source + ": no <robot> element");
  return robot;
}

}  // namespace

std::vector<LinkPair> parseSrdfDisabledPairs(const std::string& xml, const std::string& source) {
  tinyxml2::XMLDocument doc;
  const tinyxml2::XMLElement* robot = robotElement(doc, xml, source);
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

std::vector<LinkPair> loadSrdfDisabledPairs(const std::string& path) { return parseSrdfDisabledPairs(readFile(path), path); }

SrdfSemantics parseSrdfSemantics(const std::string& xml, const std::string& source) {
  tinyxml2::XMLDocument doc;
  const tinyxml2::XMLElement* robot = robotElement(doc, xml, source);
  SrdfSemantics s;
  for (const tinyxml2::XMLElement* g = robot->FirstChildElement("group_state"); g != nullptr; g = g->NextSiblingElement("group_state")) {
    const std::string at = source + ": <group_state> at line " + std::to_string(g->GetLineNum());
    if (g->Attribute("name") == nullptr) throw model::ModelError(at + " needs a name");
    SrdfGroupState state{g->Attribute("name"), g->Attribute("group") != nullptr ? g->Attribute("group") : "", {}};
    for (const tinyxml2::XMLElement* j = g->FirstChildElement("joint"); j != nullptr; j = j->NextSiblingElement("joint")) {
      const char* name = j->Attribute("name");
      const char* value = j->Attribute("value");
      if (name == nullptr || value == nullptr) throw model::ModelError(at + ": <joint> needs name and value");
      const std::string text = value;
      if (text.find_first_of(" \t") != std::string::npos) continue;  // a multi-DOF joint
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (end == text.c_str() || *end != '\0')
        throw model::ModelError(at + ": joint '" + name + "': value '" + text + "' is not a number");
      state.joints[name] = v;
    }
    s.group_states.push_back(std::move(state));
  }
  for (const tinyxml2::XMLElement* e = robot->FirstChildElement("end_effector"); e != nullptr; e = e->NextSiblingElement("end_effector")) {
    const char* link = e->Attribute("parent_link");
    if (link == nullptr) continue;
    if (std::find(s.end_effector_links.begin(), s.end_effector_links.end(), link) == s.end_effector_links.end())
      s.end_effector_links.emplace_back(link);
  }
  return s;
}

SrdfSemantics loadSrdfSemantics(const std::string& path) { return parseSrdfSemantics(readFile(path), path); }

}  // namespace capstack::collision
