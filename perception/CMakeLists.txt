# capstack_perception: camera images → AprilTag detections → object poses (docs/markers.md).
# Depends on capstack_core (shapes, JSON helpers, kinematics); the core never depends on it.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc calib3d imgcodecs videoio)
find_package(PkgConfig REQUIRED)
pkg_check_modules(APRILTAG REQUIRED IMPORTED_TARGET apriltag)
# libjpeg directly (the one OpenCV links): its warnings about truncated or corrupt data must be
# errors (image_decoder.cpp); zlib's crc32 checks PNG chunks before anything is decoded.
find_package(JPEG REQUIRED)
find_package(ZLIB REQUIRED)

file(GLOB CAPSTACK_PERCEPTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(capstack_perception STATIC ${CAPSTACK_PERCEPTION_SOURCES})
target_include_directories(capstack_perception PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(capstack_perception SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(capstack_perception
  PUBLIC capstack_core ${OpenCV_LIBS} PkgConfig::APRILTAG Threads::Threads
  PRIVATE capstack_warnings JPEG::JPEG ZLIB::ZLIB)

add_executable(capstack-tag-sequence ${CMAKE_CURRENT_SOURCE_DIR}/tools/tag_sequence_main.cpp)
target_link_libraries(capstack-tag-sequence PRIVATE capstack_perception capstack_warnings)
