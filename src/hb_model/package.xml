<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hb_model</name>
  <version>0.1.0</version>
  <description>Physics of the hydrostatic bearing rig: bearing model (paper Eq. 1-8, Table 1), valve model (Eq. 12), load profiles, ZOH discretisation.</description>
  <maintainer email="maintainers@hbrig.invalid">hbrig maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
