<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catheter_bringup</name>
  <version>0.1.0</version>
  <description>What starts a graph: the one-command demo on the simulator and its figure, the one command around a real handle, the scripted clinician, the task scoring.</description>
  <maintainer email="maintainers@catheter-teleop.org">Catheter teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>catheter_common</exec_depend>
  <exec_depend>catheter_msgs</exec_depend>
  <exec_depend>catheter_kinematics</exec_depend>
  <exec_depend>catheter_navigation</exec_depend>
  <exec_depend>catheter_harness</exec_depend>
  <!-- the graphs it starts run their nodes as processes (no import): -->
  <exec_depend>catheter_sim</exec_depend>
  <exec_depend>catheter_driver</exec_depend>
  <exec_depend>catheter_teleop</exec_depend>
  <exec_depend>catheter_bags</exec_depend>
  <exec_depend>catheter_console</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
