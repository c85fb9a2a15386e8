find_package(GTest REQUIRED)
find_package(orocos_kdl REQUIRED)
include(GoogleTest)

# Every tests/unit/<module>_test.cpp is one test executable.
file(GLOB CAPSTACK_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*_test.cpp)
foreach(src ${CAPSTACK_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support ${orocos_kdl_INCLUDE_DIRS})
  target_link_libraries(${name} PRIVATE capstack_core capstack_warnings GTest::gtest_main GTest::gmock urdfdom::urdfdom_model
    fcl ${orocos_kdl_LIBRARIES} nlohmann_json::nlohmann_json)
  target_compile_definitions(${name} PRIVATE
    CAPSTACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    CAPSTACK_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
  if(name MATCHES "^robot_")
    target_link_libraries(${name} PRIVATE capstack_robot)
  endif()
  if(name MATCHES "^markers_")
    target_link_libraries(${name} PRIVATE capstack_perception)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endforeach()

# The installed library: find_package(capstack) and pkg-config from a scratch prefix. Not under the
# sanitizers (the consumer would need their runtime on its own link line).
if(NOT CAPSTACK_SANITIZE)
  add_test(NAME install_consumer COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(install_consumer PROPERTIES TIMEOUT 300)
endif()
