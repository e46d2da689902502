<?xml version="1.0"?>
<!-- A small arm of modcal_pin's own (tests): four revolute joints and a tool, every joint origin read
     from a YAML in the layout of modcal calibrate (xacro overlay). xacro arm.urdf.xacro [origins:=FILE] -->
<robot xmlns:xacro="http://wiki.ros.org/xacro" name="yaml_arm">
  <xacro:arg name="origins" default="arm_origins.yaml"/>
  <xacro:property name="calibration" value="${xacro.load_yaml('$(arg origins)')}"/>
  <xacro:macro name="link_box" params="name length">
    <link name="${name}">
      <visual><origin xyz="0 0 ${length / 2}"/><geometry><box size="0.05 0.05 ${length}"/></geometry></visual>
    </link>
  </xacro:macro>
  <xacro:macro name="arm_joint" params="name parent child">
    <joint name="${name}" type="revolute">
      <parent link="${parent}"/>
      <child link="${child}"/>
      <origin xyz="${calibration.joints[name].xyz}" rpy="${calibration.joints[name].rpy}"/>
      <axis xyz="0 0 1"/>
      <limit lower="-3" upper="3" effort="10" velocity="1"/>
    </joint>
  </xacro:macro>
  <xacro:link_box name="base" length="0.05"/>
  <xacro:link_box name="column" length="0.25"/>
  <joint name="base_to_column" type="fixed">
    <parent link="base"/>
    <child link="column"/>
    <origin xyz="${calibration.joints.base_to_column.xyz}" rpy="${calibration.joints.base_to_column.rpy}"/>
  </joint>
  <xacro:link_box name="turret" length="0.1"/>
  <xacro:link_box name="upper_arm" length="0.4"/>
  <xacro:link_box name="forearm" length="0.3"/>
  <xacro:link_box name="hand" length="0.1"/>
  <link name="tcp"/>
  <xacro:arm_joint name="pan" parent="column" child="turret"/>
  <xacro:arm_joint name="lift" parent="turret" child="upper_arm"/>
  <xacro:arm_joint name="elbow" parent="upper_arm" child="forearm"/>
  <xacro:arm_joint name="wrist" parent="forearm" child="hand"/>
  <joint name="tool_mount" type="fixed">
    <parent link="hand"/>
    <child link="tcp"/>
    <origin xyz="${calibration.joints.tool_mount.xyz}" rpy="${calibration.joints.tool_mount.rpy}"/>
  </joint>
</robot>
