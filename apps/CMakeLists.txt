add_executable(capstack-demo demo_main.cpp)
target_link_libraries(capstack-demo PRIVATE capstack_core capstack_warnings)
add_executable(capstack-fit fit_main.cpp)
target_link_libraries(capstack-fit PRIVATE capstack_core capstack_warnings)
