<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bb_hardware</name>
  <version>0.1.0</version>
  <description>Drivers of the real robot: MPU-6050 over Linux I2C, H-bridge motors and quadrature encoders on GPIO, and their emulation against the simulator.</description>
  <maintainer email="maintainers@balancebot.dev">balancebot maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>bb_common</exec_depend>
  <exec_depend>bb_description</exec_depend>
  <exec_depend>bb_imu</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>
  <exec_depend>python3-gpiozero</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
