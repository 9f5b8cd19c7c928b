<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>arm_scenario</name>
  <version>0.1.0</version>
  <description>The arm and its experiment, below simulator and controller: arm model and URDF, expression grammar and time signals, signal check, scenario loader (with the paper's scenario) and metrics. Pure numpy; the rigid-body model of a URDF arm uses pinocchio.</description>
  <maintainer email="ftc-maintainers@example.org">FTC maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- pinocchio (PyPI pin==4.1.0; ros-jazzy-pinocchio on apt): rigid_body.py -->
  <exec_depend>pinocchio</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
