# capstack-server: control loop thread + HTTP/WebSocket API (docs/server.md, docs/protocol.md).
# Boost.Beast/Asio are header-only in Boost 1.74.

# The command parser has no dependency on the core, so the fuzz target can build it alone.
add_library(capstack_server_protocol STATIC src/protocol/command.cpp)
target_include_directories(capstack_server_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(capstack_server_protocol PUBLIC nlohmann_json::nlohmann_json PRIVATE capstack_warnings)

# Robot backends (docs/configuration.md, "Robot backends"): server -> core; MuJoCo 2.2.2 from Debian.
# Debian's mujocoConfig.cmake lists /usr/include/libqhull_r/, which nothing needs and which exists
# only with libqhull-dev: the header and the library are found directly instead.
find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
find_library(MUJOCO_LIBRARY mujoco REQUIRED)
add_library(capstack_mujoco INTERFACE)
target_include_directories(capstack_mujoco SYSTEM INTERFACE ${MUJOCO_INCLUDE_DIR})
target_link_libraries(capstack_mujoco INTERFACE ${MUJOCO_LIBRARY})
add_library(capstack_robot STATIC src/robot/backend.cpp src/robot/measurement_check.cpp src/robot/mjcf_writer.cpp src/robot/mujoco_robot.cpp
  src/robot/driver_protocol.cpp src/robot/driver_robot.cpp)
target_include_directories(capstack_robot PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(capstack_robot PUBLIC capstack_core capstack_mujoco PRIVATE capstack_warnings)

add_executable(capstack-server
  src/main.cpp
  src/config/options.cpp
  src/loop/control_loop.cpp
  src/loop/skeleton_driver.cpp
  src/loop/grippers.cpp
  src/record/recorder.cpp
  src/state/metrics.cpp
  src/protocol/state_json.cpp
  src/net/hub.cpp
  src/net/listener.cpp
  src/net/http_session.cpp
  src/net/websocket_session.cpp
  src/net/driver_session.cpp
  src/net/static_files.cpp
  src/net/robot_geometry.cpp
  src/net/tls.cpp
  src/foxglove/channels.cpp
  src/foxglove/client_publish.cpp
  src/foxglove/encoder.cpp
  src/foxglove/session.cpp
  src/loop/marker_objects.cpp
  src/perception/marker_worker.cpp
  src/perception/camera_capture.cpp)
# GCC's middle end reports -Wnull-dereference inside inlined Asio code, where system-header
# suppression does not reach; our own code keeps the warning through the other TUs.
set_source_files_properties(src/main.cpp src/net/hub.cpp src/net/listener.cpp src/net/http_session.cpp
  src/net/websocket_session.cpp src/net/driver_session.cpp src/foxglove/session.cpp bench/server_bench.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
find_package(OpenSSL REQUIRED)  # HTTPS/WSS (Debian's libssl-dev)
target_link_libraries(capstack-server PRIVATE capstack_server_protocol capstack_robot capstack_core capstack_perception capstack_warnings Boost::headers
  OpenSSL::SSL OpenSSL::Crypto Threads::Threads)
target_compile_definitions(capstack-server PRIVATE CAPSTACK_SOURCE_DIR="${PROJECT_SOURCE_DIR}" BOOST_BEAST_USE_STD_STRING_VIEW)

if(CAPSTACK_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/server_bench.cpp)
  add_executable(capstack-server-bench bench/server_bench.cpp)
  target_link_libraries(capstack-server-bench PRIVATE capstack_warnings Boost::headers Threads::Threads)
  target_compile_definitions(capstack-server-bench PRIVATE BOOST_BEAST_USE_STD_STRING_VIEW)
endif()

if(CAPSTACK_BUILD_TESTS AND EXISTS ${PROJECT_SOURCE_DIR}/tests/api/test_server.py)
  enable_testing()  # this directory is added before the top level enables testing
endif()
if(CAPSTACK_BUILD_TESTS AND EXISTS ${PROJECT_SOURCE_DIR}/tests/api/test_server.py)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/api ${CMAKE_CURRENT_BINARY_DIR}/api-tests)
endif()
