cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# Only TFMessage, the message of /tf, defined as in Jazzy (so its type hash is
# the same), for the venv: PyPI serves no tf2_msgs wheel for Jazzy. A ROS
# install's tf2_msgs also has TF2Error, the FrameGraph service and the
# LookupTransform action, which nothing here uses.
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
