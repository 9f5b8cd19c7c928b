<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ftc_runtime</name>
  <version>0.1.0</version>
  <description>What every node and tool of the FTC system shares at run time: the parameter engine that reads each node's schema (data), the node runner (signals, executor slices, final stats, acknowledgement waits) and the child-process helper.</description>
  <maintainer email="ftc-maintainers@example.org">FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ftc_msgs_py</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
