<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>utm_auv_bringup</name>
  <version>0.1.0</version>
  <description>Brings the UTM-AUV graphs up and studies them: launch files (simulated graph, vehicle graph) and the offline graph (the node graph's runtimes wired in one process without DDS). The only package that depends on both the simulator and the onboard packages.</description>
  <maintainer email="maintainers@utm-auv.example.org">UTM-AUV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>utm_auv_common</exec_depend>
  <exec_depend>utm_auv_msgs</exec_depend>
  <exec_depend>utm_auv_sim</exec_depend>
  <exec_depend>utm_auv_control</exec_depend>
  <exec_depend>utm_auv_guidance</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
