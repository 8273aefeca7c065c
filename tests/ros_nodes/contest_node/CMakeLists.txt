cmake_minimum_required(VERSION 3.0.2)
project(contest_node)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(catkin REQUIRED COMPONENTS roscpp geometry_msgs nav_msgs sensor_msgs kobuki_msgs)

catkin_package(CATKIN_DEPENDS roscpp geometry_msgs nav_msgs sensor_msgs kobuki_msgs)

include_directories(${catkin_INCLUDE_DIRS})

add_executable(contest_node src/contest_node.cpp)
# kobuki_msgs is built in the same workspace: generate its headers first.
add_dependencies(contest_node ${catkin_EXPORTED_TARGETS})
target_link_libraries(contest_node ${catkin_LIBRARIES})
