<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.1.0</version>
  <description>The standard tf2_msgs/msg/TFMessage interface (the type of /tf and /tf_static), built
    locally for the project venv because PyPI ships no tf2_msgs wheel (scripts/build_msgs.sh).
    Only TFMessage: no FrameGraph service or LookupTransform action.</description>
  <maintainer email="affgrasp@example.com">Aff-Grasp cell developers</maintainer>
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
