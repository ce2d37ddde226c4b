<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>utm_auv_campaign</name>
  <version>0.1.0</version>
  <description>Monte Carlo campaigns off the vehicle: a campaign file of distributions over the vehicle's coefficients, trim, sensor errors, sea, initial conditions and controller parameters; one deterministic offline-graph run per sample (seed from the campaign seed and the run index), serially or on Dask (a LocalCluster or a remote scheduler); one Parquet row per run, a percentile summary and envelope figures. Depends on the simulator and the offline graph; the onboard packages never depend on it.</description>
  <maintainer email="maintainers@utm-auv.example.org">UTM-AUV maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>utm_auv_common</exec_depend>
  <exec_depend>utm_auv_sim</exec_depend>
  <exec_depend>utm_auv_control</exec_depend>
  <exec_depend>utm_auv_bringup</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
