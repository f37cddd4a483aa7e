<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gyrocompass_sim</name>
  <version>0.1.0</version>
  <description>Simulation of a ship's gyrocompass (Koshlyakov's gyrohorizon-compass and Bashirov's gimbaled gyrocompass) under ship motion, with stability diagnostics and MCAP recording.</description>
  <maintainer email="gyrocompass_sim@example.org">gyrocompass_sim developers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>gyrocompass_msgs</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>builtin_interfaces</depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
