# capstack_core: the library. One folder per concern under src/ and include/capstack/.
file(GLOB_RECURSE CAPSTACK_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
find_package(assimp REQUIRED)  # mesh files (STL, COLLADA, OBJ); private to core
add_library(capstack_core STATIC ${CAPSTACK_CORE_SOURCES})
target_include_directories(capstack_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(capstack_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE capstack_warnings fcl urdfdom::urdfdom_model tinyxml2::tinyxml2 assimp::assimp)
