<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>utm_auv_design</name>
  <version>0.1.0</version>
  <description>Controller design from the vehicle model, off the vehicle: the trim state for a speed and depth, the Jacobians of the 6-DOF model there, the decoupled speed, steering and diving subsystems as state-space models and transfer functions (scipy). A design tool: it depends on the simulator's model; the onboard packages never depend on it.</description>
  <maintainer email="maintainers@utm-auv.example.org">UTM-AUV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>utm_auv_common</exec_depend>
  <exec_depend>utm_auv_sim</exec_depend>
  <exec_depend>utm_auv_control</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
