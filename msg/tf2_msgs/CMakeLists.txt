cmake_minimum_required(VERSION 3.16)
project(tf2_msgs NONE)
# rosidl generates and compiles C and C++ type support; enable the languages here
# so the generators find the compilers.
enable_language(C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
