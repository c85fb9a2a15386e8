cmake_minimum_required(VERSION 3.25)
project(capstack VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

option(CAPSTACK_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(CAPSTACK_WERROR "Treat warnings as errors" ON)
option(CAPSTACK_BUILD_TESTS "Build the tests" ON)
option(CAPSTACK_BUILD_BENCHMARKS "Build the benchmarks" ON)

# Warnings for our own targets only (third-party headers are included as SYSTEM).
add_library(capstack_warnings INTERFACE)
target_compile_options(capstack_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
  -Woverloaded-virtual -Wconversion -Wno-sign-conversion -Wnull-dereference -Wdouble-promotion
  -Wformat=2 -Wimplicit-fallthrough
  $<$<BOOL:${CAPSTACK_WERROR}>:-Werror>)

if(CAPSTACK_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(fcl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(tinyxml2 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)

add_subdirectory(core)
add_subdirectory(perception)
add_subdirectory(apps)
add_subdirectory(server)

# The installed library: `cmake --install build/release --prefix DIR` gives find_package(capstack)
# (target capstack::core) and pkg-config's capstack.pc; docs/robots.md shows both in use.
install(EXPORT capstackTargets NAMESPACE capstack:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/capstack)
configure_package_config_file(cmake/capstackConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/capstackConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/capstack)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/capstackConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/capstackConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/capstackConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/capstack)
# pkg-config finds the prefix from the file's own place, so `cmake --install --prefix` anywhere works.
file(RELATIVE_PATH CAPSTACK_PC_TO_PREFIX "/${CMAKE_INSTALL_LIBDIR}/pkgconfig" "/")
configure_file(cmake/capstack.pc.in ${CMAKE_CURRENT_BINARY_DIR}/capstack.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/capstack.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/capstack/models)

if(CAPSTACK_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(CAPSTACK_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
