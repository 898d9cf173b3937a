<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_bringup</name>
  <version>0.1.0</version>
  <description>Scenario files, the system runner (ftc-run), the bag recorder node, replay (ftc-replay) and bag recovery (ftc-bag).</description>
  <maintainer email="ftc@example.com">FTC team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>ftc_common</exec_depend>
  <exec_depend>ftc_analysis</exec_depend>
  <exec_depend>manip_plant</exec_depend>
  <exec_depend>netdelay_relay</exec_depend>
  <exec_depend>fault_observer</exec_depend>
  <exec_depend>ftc_controller</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
