<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_core</name>
  <version>0.1.0</version>
  <description>The rig's logic without ROS: parameter tables and files, the shared rig values, the last gate before the valves, real-time bookkeeping, domain leases.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>hb_model</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
