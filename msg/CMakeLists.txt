cmake_minimum_required(VERSION 3.16)
project(leg_msgs NONE)
# rosidl generates and compiles C and C++ type support; enable the languages here
# so the generators find the compilers.
enable_language(C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/KneeCalibration.msg"
  "msg/LegJointAngles.msg"
  "msg/ModelError.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
