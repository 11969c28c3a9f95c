<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catheter_bags</name>
  <version>0.1.0</version>
  <description>Recording and replay of the stack's topics as rosbag2 bags (bag_record, bag_play), without rosbag2.</description>
  <maintainer email="maintainers@catheter-teleop.org">Catheter teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>catheter_common</exec_depend>
  <exec_depend>catheter_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags, lz4 and mcap come from PyPI (requirements.txt): no rosdep key -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
