<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>TFMessage of tf2_msgs, for the project's virtual environment only (tools/bootstrap.py builds it there): PyPI serves no tf2_msgs for Jazzy. A ROS install or colcon workspace uses the system's tf2_msgs; tools/ carries the ignore markers so that this one never shadows it.</description>
  <maintainer email="maintainers@catheter-teleop.org">Catheter teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
