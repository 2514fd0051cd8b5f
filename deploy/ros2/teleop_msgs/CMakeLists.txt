cmake_minimum_required(VERSION 3.8)
project(teleop_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

# Generated from teleop's protocol crate (protocol/src/schema.rs, protocol/src/plot.rs);
# protocol/tests/ros2_package.rs checks these files against it.
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/SlaveCommand.msg"
  "msg/SlaveState.msg"
  "msg/MasterState.msg"
  "msg/Event.msg"
  "msg/LiveMaster.msg"
  "msg/LiveSlave.msg"
)

ament_package()
