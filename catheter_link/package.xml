<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catheter_link</name>
  <version>0.1.0</version>
  <description>The operator link: the operator's host and the robot's joined over Zenoh with mutual TLS and access control, DDS local on each (link_node, make_certs).</description>
  <maintainer email="maintainers@catheter-teleop.org">Catheter teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>catheter_common</exec_depend>
  <exec_depend>catheter_msgs</exec_depend>
  <exec_depend>python3-cryptography</exec_depend>
  <!-- eclipse-zenoh comes from PyPI (requirements.txt): no rosdep key -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
