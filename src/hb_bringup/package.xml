<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_bringup</name>
  <version>0.1.0</version>
  <description>Launch files and parameter files of the hydrostatic bearing rig.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>hb_plant</exec_depend>
  <exec_depend>hb_controller</exec_depend>
  <exec_depend>hb_valve_driver</exec_depend>
  <exec_depend>hb_console</exec_depend>
  <exec_depend>hb_core</exec_depend>
  <exec_depend>hb_common</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
