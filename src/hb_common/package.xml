<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_common</name>
  <version>0.1.0</version>
  <description>Shared helpers of the hydrostatic bearing rig packages.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>hb_msgs</exec_depend>
  <exec_depend>hb_model</exec_depend>
  <exec_depend>hb_core</exec_depend>

  <exec_depend>std_srvs</exec_depend>
  <!-- hb_common.testing, the test-support module the other packages' tests import (as launch_testing) -->
  <exec_depend>python3-pytest</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>builtin_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
