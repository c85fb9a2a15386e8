// Loads a URDF through the installed library and prints the pose of every link at the neutral
// configuration, so run.sh can compare the CMake and pkg-config builds of this file.
#include <capstack/kinematics/kinematics.hpp>
#include <capstack/model/robot_model.hpp>

#include <cstdio>
#include <exception>

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s robot.urdf\n", argv[0]);
    return 2;
  }
  try {
    const auto model = capstack::model::loadUrdfFile(argv[1]);
    capstack::kinematics::KinematicsData data(model);
    capstack::kinematics::forwardKinematics(model, data, model.neutralConfiguration());
    std::printf("%s: %zu links, %d joints in q\n", model.name.c_str(), model.links.size(), model.nq);
    for (std::size_t i = 0; i < model.links.size(); ++i) {
      const auto p = data.X_WL[i].translation();
      std::printf("%s %.9f %.9f %.9f\n", model.links[i].name.c_str(), p.x(), p.y(), p.z());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
