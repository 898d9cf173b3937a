<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_analysis</name>
  <version>0.1.0</version>
  <description>ROS-free reference simulation, bag metrics, figures and reports for the FTC experiments.</description>
  <maintainer email="ftc@example.com">FTC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>manip_model</exec_depend>
  <exec_depend>manip_plant</exec_depend>
  <exec_depend>netdelay_relay</exec_depend>
  <exec_depend>ftc_controller</exec_depend>
  <exec_depend>fault_observer</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-plotly</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
