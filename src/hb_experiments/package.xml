<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_experiments</name>
  <version>0.1.0</version>
  <description>Experiment runners: rig nodes as processes, recorded; the step-load and valve experiments, controller replay, the DDS cross-check, bag reports.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>hb_msgs</exec_depend>
  <exec_depend>hb_common</exec_depend>
  <exec_depend>hb_model</exec_depend>
  <exec_depend>hb_core</exec_depend>
  <exec_depend>hb_plant</exec_depend>
  <exec_depend>hb_controller</exec_depend>
  <exec_depend>hb_valve_driver</exec_depend>
  <exec_depend>hb_console</exec_depend>
  <exec_depend>hb_bringup</exec_depend>
  <exec_depend>hb_bag</exec_depend>
  <exec_depend>hb_sysid</exec_depend>
  <exec_depend>hb_analysis</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
