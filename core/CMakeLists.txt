# capstack_core: the library. One folder per concern under src/ and include/capstack/.
file(GLOB_RECURSE CAPSTACK_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# The batched capsule kernel takes four square roots at once; with errno semantics GCC keeps them
# scalar (sqrt results are correctly rounded either way).
set_source_files_properties(src/geometry/capsule_batch.cpp PROPERTIES COMPILE_OPTIONS -fno-math-errno)
find_package(assimp REQUIRED)  # mesh files (STL, COLLADA, OBJ); private to core
add_library(capstack_core STATIC ${CAPSTACK_CORE_SOURCES})
add_library(capstack::core ALIAS capstack_core)
set_target_properties(capstack_core PROPERTIES EXPORT_NAME core)
target_compile_features(capstack_core PUBLIC cxx_std_20)
target_include_directories(capstack_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# The private libraries still reach the consumer's link line (the library is static); the
# installed package config finds them (cmake/capstackConfig.cmake.in).
target_link_libraries(capstack_core
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE $<BUILD_INTERFACE:capstack_warnings> fcl urdfdom::urdfdom_model tinyxml2::tinyxml2 assimp::assimp)

install(TARGETS capstack_core EXPORT capstackTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/capstack DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
