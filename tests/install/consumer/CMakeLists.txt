# A program outside the capstack tree, built against an installed capstack (tests/install/run.sh).
cmake_minimum_required(VERSION 3.25)
project(capstack_consumer LANGUAGES CXX)
find_package(capstack 0.1 REQUIRED)
add_executable(capstack_consumer main.cpp)
target_link_libraries(capstack_consumer PRIVATE capstack::core)
