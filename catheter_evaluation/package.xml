<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>catheter_evaluation</name>
  <version>0.1.0</version>
  <description>make eval: the navigator against a kinematic baseline on generated anatomies, offline on the physical catheter (no ROS).</description>
  <maintainer email="maintainers@catheter-teleop.org">Catheter teleoperation maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>catheter_kinematics</exec_depend>
  <exec_depend>catheter_navigation</exec_depend>
  <exec_depend>catheter_sim</exec_depend>
  <exec_depend>catheter_bringup</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
