<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_sysid</name>
  <version>0.1.0</version>
  <description>System identification of the rig: excitation signals and node, the valve fit, its reports.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>hb_msgs</exec_depend>
  <exec_depend>hb_common</exec_depend>
  <exec_depend>hb_model</exec_depend>
  <exec_depend>hb_core</exec_depend>
  <exec_depend>hb_bag</exec_depend>
  <exec_depend>hb_valve_driver</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>hb_analysis</test_depend>
  <test_depend>hb_bringup</test_depend>
  <test_depend>hb_plant</test_depend>
  <test_depend>rosgraph_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
