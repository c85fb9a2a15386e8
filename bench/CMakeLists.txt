find_package(benchmark REQUIRED)
find_package(orocos_kdl REQUIRED)

# Every bench/<topic>_bench.cpp is one benchmark executable bin/bench_<topic>.
file(GLOB CAPSTACK_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
foreach(src ${CAPSTACK_BENCHES})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX REPLACE "_bench$" "" topic ${name})
  add_executable(bench_${topic} ${src})
  target_include_directories(bench_${topic} PRIVATE ${orocos_kdl_INCLUDE_DIRS} ${PROJECT_SOURCE_DIR}/tests/support ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(bench_${topic} PRIVATE capstack_core capstack_warnings benchmark::benchmark urdfdom::urdfdom_model nlohmann_json::nlohmann_json
    fcl ${orocos_kdl_LIBRARIES})
  if(topic STREQUAL "markers")
    target_link_libraries(bench_${topic} PRIVATE capstack_perception)
  endif()
  target_compile_definitions(bench_${topic} PRIVATE CAPSTACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endforeach()
