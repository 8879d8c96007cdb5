<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fpj_tools</name>
  <version>0.1.0</version>
  <description>fpj shop tools (deployable, no simulator): fpj-bag, fpj-replay, fpj-sysid (fit; run needs fpj_studies).</description>
  <maintainer email="fpj@example.org">fpj developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>fpj_interfaces</exec_depend>
  <exec_depend>fpj_common</exec_depend>
  <exec_depend>fpj_recording</exec_depend>
  <exec_depend>fpj_control</exec_depend>
  <exec_depend>fpj_thermal</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
