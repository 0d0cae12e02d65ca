<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>swerve_icr_ros</name>
  <version>0.1.0</version>
  <description>
    ICR-based master-slave kinematic model and feedback-linearization pose controller for
    swerve (centered orientable conventional wheel) robots, with a SPARK MAX SocketCAN
    hardware interface and a simulated hardware node.
  </description>
  <!-- The address the project's commits carry; it has no mailbox. Reach the maintainers
       through the project's issue tracker. -->
  <maintainer email="maintainers@users.noreply.swerveicrros.example">swerve_icr_ros maintainers (contact: the project's issue tracker)</maintainer>
  <license file="LICENSE">Apache-2.0</license>

  <!-- Exactly what swerve_icr_ros/ imports (grep '^\s*(from|import) ' swerve_icr_ros). -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- What test/ imports beyond the above. -->
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
