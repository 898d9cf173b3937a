<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_example_laws</name>
  <version>0.1.0</version>
  <description>An example of a control law in a package of its own: computed torque with fault compensation, found by ftc_controller through its entry point.</description>
  <maintainer email="ftc@example.com">FTC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>fault_observer</exec_depend>
  <exec_depend>ftc_common</exec_depend>
  <exec_depend>ftc_controller</exec_depend>
  <exec_depend>manip_model</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
