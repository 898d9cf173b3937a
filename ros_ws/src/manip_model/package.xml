<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>manip_model</name>
  <version>0.1.0</version>
  <description>ROS-free model of the two-link arm of the paper: M, C, g, forward dynamics, energy, RK4, desired trajectory.</description>
  <maintainer email="ftc@example.com">FTC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>example-robot-data</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
