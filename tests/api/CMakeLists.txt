# Scripted API tests: each test starts the real capstack-server on a free port and talks to it
# over HTTP and WebSocket (Debian's python3-websockets). One ctest test per unittest class.
enable_testing()
find_program(CAPSTACK_SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT CAPSTACK_SYSTEM_PYTHON3)
  find_program(CAPSTACK_SYSTEM_PYTHON3 python3 REQUIRED)
endif()

# capstack_api_tests(SCRIPT test_x.py [PREFIX P] [TIMEOUT s] GROUPS A B ...): ctest test api.<P><A>
# runs class <P><A>Test of the script.
function(capstack_api_tests)
  cmake_parse_arguments(ARG "" "SCRIPT;PREFIX;TIMEOUT" "GROUPS" ${ARGN})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 180)
  endif()
  foreach(group ${ARG_GROUPS})
    add_test(NAME api.${ARG_PREFIX}${group}
      COMMAND ${CAPSTACK_SYSTEM_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/${ARG_SCRIPT} ${ARG_PREFIX}${group}Test
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
    set_tests_properties(api.${ARG_PREFIX}${group} PROPERTIES TIMEOUT ${ARG_TIMEOUT}
      ENVIRONMENT "CAPSTACK_SERVER=$<TARGET_FILE:capstack-server>;CAPSTACK_TAG_SEQUENCE=$<TARGET_FILE:capstack-tag-sequence>;CAPSTACK_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endforeach()
endfunction()

capstack_api_tests(SCRIPT test_server.py
  GROUPS Http Static Origin Hello Commands Stack StrictFields Pairs Objects Roles Safety Backpressure BadInput Shutdown)
# Fan-out: 128 viewers and a stalled client, no frame lost by the responsive ones.
capstack_api_tests(SCRIPT test_fanout.py TIMEOUT 120 GROUPS FanOut)
# State-frame fields for visualisers (link poses, object slots).
capstack_api_tests(SCRIPT test_state_frames.py GROUPS Links ObjectSlot)
# Marker perception end to end: frames rendered by capstack-tag-sequence.
capstack_api_tests(SCRIPT test_markers.py TIMEOUT 300 GROUPS Markers MarkersToken MarkersRoles MarkersTargetModes MarkersTargetModesNoPerception MarkersLinkCamera MarkersCapture MarkersRecord MarkersImages)
# Skeleton teleoperation end to end; the demo replay takes ~25 s.
capstack_api_tests(SCRIPT test_skeleton.py PREFIX Skeleton TIMEOUT 240 GROUPS Formats BadInput Drop Demo Record Gate Acks Lag)
# Motion quality at the full stream rate (500 Hz): our own distances, FK and accelerations from
# the streamed frames; Geometry is the no-server self-check of that code.
capstack_api_tests(SCRIPT test_motion_quality.py PREFIX Motion TIMEOUT 240
  GROUPS Geometry TorsoHold BoxDrive BoxNormalDrive SphereDrive CapsuleDrive)
# HTTPS/WSS with a self-signed and with given certificates (docs/server.md, "HTTPS").
capstack_api_tests(SCRIPT test_tls.py PREFIX Tls TIMEOUT 120 GROUPS SelfSigned Files)
# The gripper command: joints through the posture task, or an event (docs/protocol.md, gripper).
capstack_api_tests(SCRIPT test_gripper.py PREFIX Gripper GROUPS Joints Event)
# Robot backends: the MuJoCo physics behind the server, closed-loop state and robot faults.
capstack_api_tests(SCRIPT test_robot_backend.py PREFIX Robot GROUPS Mujoco MujocoFault)
# The robot's drawable geometry: link kinematics, visual elements and the mesh route (the UR5 and the
# Panda of ../shared are skipped when absent).
capstack_api_tests(SCRIPT test_meshes.py PREFIX Meshes TIMEOUT 120 GROUPS Bundled Robots)
# Bring your own robot: capstack-init and capstack-server --urdf on the shipped Panda and UR5
# (../shared; skipped when absent) and on the bundled robot.
capstack_api_tests(SCRIPT test_robots.py PREFIX Robots TIMEOUT 120 GROUPS Panda Ur5 Bundled)
# The driver backend with the reference driver clients/driver.py (docs/driver.md).
capstack_api_tests(SCRIPT test_driver.py PREFIX Driver TIMEOUT 120 GROUPS Handshake Streaming Silence BadFrames)
