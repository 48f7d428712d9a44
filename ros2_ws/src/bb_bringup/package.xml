<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bb_bringup</name>
  <version>0.1.0</version>
  <description>How the balancebot graph is started: the launcher library, the graph definition, the batch path.</description>
  <maintainer email="maintainers@balancebot.dev">balancebot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>bb_description</exec_depend>
  <exec_depend>bb_common</exec_depend>
  <exec_depend>bb_sim</exec_depend>
  <exec_depend>bb_imu</exec_depend>
  <exec_depend>bb_kalman</exec_depend>
  <exec_depend>bb_control</exec_depend>
  <exec_depend>bb_hardware</exec_depend>
  <!-- tools/bb_ros2cli (pip, scripts/setup.sh): message definitions and the bag writer -->
  <!-- pip (requirements.txt): gym_env (Gymnasium), sweep (Dask distributed, only with an address) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-gymnasium</exec_depend>
  <exec_depend>python3-distributed</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
