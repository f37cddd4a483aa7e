cmake_minimum_required(VERSION 3.8)
project(gyrocompass_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Heading.msg"
  "msg/GyroState.msg"
  "msg/ShipMotion.msg"
  "msg/StabilityReport.msg"
  "msg/RecorderWritten.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()

include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/wheel_include_dirs.cmake)
