# Scripted API tests: each test starts the real capstack-server on a free port and talks to it
# over HTTP and WebSocket (Debian's python3-websockets).
enable_testing()
find_program(CAPSTACK_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT CAPSTACK_SYSTEM_PYTHON3)
  find_program(CAPSTACK_SYSTEM_PYTHON3 python3 REQUIRED)
endif()
set(CAPSTACK_API_TESTS Http Static Origin Hello Commands Stack Pairs Objects Roles Safety Backpressure BadInput Shutdown)
foreach(group ${CAPSTACK_API_TESTS})
  add_test(NAME api.${group}
    COMMAND ${CAPSTACK_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_server.py ${group}Test
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(api.${group} PROPERTIES TIMEOUT 180
    ENVIRONMENT "CAPSTACK_SERVER=$<TARGET_FILE:capstack-server>;CAPSTACK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()

# State-frame fields for visualisers (link poses, object slots).
foreach(group Links ObjectSlot)
  add_test(NAME api.${group}
    COMMAND ${CAPSTACK_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_state_frames.py ${group}Test
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(api.${group} PROPERTIES TIMEOUT 180
    ENVIRONMENT "CAPSTACK_SERVER=$<TARGET_FILE:capstack-server>;CAPSTACK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()

# Marker perception end to end (tests/api/test_markers.py): frames rendered by capstack-tag-sequence.
foreach(group Markers MarkersToken)
  add_test(NAME api.${group}
    COMMAND ${CAPSTACK_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_markers.py ${group}Test
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(api.${group} PROPERTIES TIMEOUT 300
    ENVIRONMENT "CAPSTACK_SERVER=$<TARGET_FILE:capstack-server>;CAPSTACK_TAG_SEQUENCE=$<TARGET_FILE:capstack-tag-sequence>;CAPSTACK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
# Skeleton teleoperation end to end (tests/api/test_skeleton.py); the demo replay takes ~25 s.
set(CAPSTACK_SKELETON_TESTS Formats BadInput Drop Demo Record)
foreach(group ${CAPSTACK_SKELETON_TESTS})
  add_test(NAME api.Skeleton${group}
    COMMAND ${CAPSTACK_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/test_skeleton.py Skeleton${group}Test
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(api.Skeleton${group} PROPERTIES TIMEOUT 240
    ENVIRONMENT "CAPSTACK_SERVER=$<TARGET_FILE:capstack-server>;CAPSTACK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
