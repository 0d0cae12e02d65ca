<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>
    tf2_msgs/msg/TFMessage only, built by swerve_icr_ros's `make venv` for a virtual
    environment of ROS 2 Jazzy PyPI wheels, which do not ship tf2_msgs. On a robot with a
    ROS install, that install's tf2_msgs is used instead; the message (and so its type hash)
    is the same.
  </description>
  <maintainer email="maintainers@users.noreply.swerveicrros.example">swerve_icr_ros maintainers (contact: the project's issue tracker)</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
