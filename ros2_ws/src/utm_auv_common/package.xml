<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>utm_auv_common</name>
  <version>0.1.0</version>
  <description>What the simulator and the onboard packages of the UTM-AUV stack both need: which publisher sent a message, trusted message sources.</description>
  <maintainer email="maintainers@utm-auv.example.org">UTM-AUV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
