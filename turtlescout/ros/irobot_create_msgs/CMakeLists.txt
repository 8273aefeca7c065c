cmake_minimum_required(VERSION 3.16)
project(irobot_create_msgs)

# A subset of irobot_create_msgs: HazardDetection and HazardDetectionVector, with the
# upstream definitions. Built by `turtlescout ros build-msgs` (turtlescout/ros/create_msgs.py)
# against ROS 2 Jazzy's PyPI wheels, the venv being the ament prefix.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/HazardDetection.msg"
  "msg/HazardDetectionVector.msg"
  DEPENDENCIES std_msgs)

ament_export_dependencies(rosidl_default_runtime)

# The wheels' imported targets name include folders of the machine that built them:
# wheel_targets.cmake (turtlescout/ros/, copied in by the build) drops those.
include(${CMAKE_CURRENT_SOURCE_DIR}/wheel_targets.cmake)

install(FILES LICENSE DESTINATION share/${PROJECT_NAME})

ament_package()
