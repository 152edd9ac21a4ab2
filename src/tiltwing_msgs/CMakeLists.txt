cmake_minimum_required(VERSION 3.8)
project(tiltwing_msgs)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FlightMode.msg"
  "msg/WingSync.msg"
  "srv/SetMode.srv"
  DEPENDENCIES std_msgs builtin_interfaces
)

# Shared rclpy helpers (parameters with ranges, QoS profiles, input checks, clean
# shutdown) used by every node of the stack; installed as the Python package
# `tiltwing_common` so sim, hal and control depend on one copy.
ament_python_install_package(tiltwing_common)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
