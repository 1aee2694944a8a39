<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_analysis</name>
  <version>0.1.0</version>
  <description>Analysis without ROS: the in-process rig loop, step metrics and plots, the controller comparison, the paper-claims report.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hb_common</exec_depend>
  <exec_depend>hb_model</exec_depend>
  <exec_depend>hb_core</exec_depend>
  <exec_depend>hb_plant</exec_depend>
  <exec_depend>hb_controller</exec_depend>
  <exec_depend>hb_valve_driver</exec_depend>
  <exec_depend>hb_bag</exec_depend>
  <exec_depend>hb_bringup</exec_depend>  <!-- its config files, found through the ament index -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
