cmake_minimum_required(VERSION 3.0.2)
project(kobuki_msgs)

# A minimal kobuki_msgs: BumperEvent only, with the upstream definition.
find_package(catkin REQUIRED COMPONENTS message_generation std_msgs)

add_message_files(DIRECTORY msg FILES BumperEvent.msg)

generate_messages(DEPENDENCIES std_msgs)

catkin_package(CATKIN_DEPENDS message_runtime std_msgs)
