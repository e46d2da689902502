<?xml version="1.0"?>
<!-- modcal_pin's own UR-style arm macro (tests only): the joint names, links and fixed frames of a
     ur_description arm, its six joint origins read from a kinematics_params YAML
     (kinematics.{shoulder ... wrist_3}.{x, y, z, roll, pitch, yaw}, kinematics.hash). No meshes. -->
<robot xmlns:xacro="http://wiki.ros.org/xacro">
  <xacro:macro name="ur_style_arm" params="prefix parent kinematics_file *origin">
    <xacro:property name="kin" value="${xacro.load_yaml(kinematics_file)['kinematics']}"/>
    <xacro:macro name="chain_joint" params="name section parent child">
      <joint name="${prefix}${name}" type="revolute">
        <parent link="${prefix}${parent}"/>
        <child link="${prefix}${child}"/>
        <origin xyz="${kin[section]['x']} ${kin[section]['y']} ${kin[section]['z']}"
                rpy="${kin[section]['roll']} ${kin[section]['pitch']} ${kin[section]['yaw']}"/>
        <axis xyz="0 0 1"/>
        <limit lower="${-2 * pi}" upper="${2 * pi}" effort="150" velocity="3.14"/>
      </joint>
    </xacro:macro>
    <xacro:macro name="fixed_joint" params="name parent child rpy">
      <link name="${prefix}${child}"/>
      <joint name="${prefix}${name}" type="fixed">
        <parent link="${prefix}${parent}"/>
        <child link="${prefix}${child}"/>
        <origin xyz="0 0 0" rpy="${rpy}"/>
      </joint>
    </xacro:macro>

    <link name="${prefix}base_link"/>
    <joint name="${prefix}base_joint" type="fixed">
      <xacro:insert_block name="origin"/>
      <parent link="${parent}"/>
      <child link="${prefix}base_link"/>
    </joint>
    <xacro:fixed_joint name="base_link-base_link_inertia" parent="base_link" child="base_link_inertia" rpy="0 0 ${pi}"/>
    <link name="${prefix}shoulder_link"/>
    <link name="${prefix}upper_arm_link"/>
    <link name="${prefix}forearm_link"/>
    <link name="${prefix}wrist_1_link"/>
    <link name="${prefix}wrist_2_link"/>
    <link name="${prefix}wrist_3_link"/>
    <xacro:chain_joint name="shoulder_pan_joint" section="shoulder" parent="base_link_inertia" child="shoulder_link"/>
    <xacro:chain_joint name="shoulder_lift_joint" section="upper_arm" parent="shoulder_link" child="upper_arm_link"/>
    <xacro:chain_joint name="elbow_joint" section="forearm" parent="upper_arm_link" child="forearm_link"/>
    <xacro:chain_joint name="wrist_1_joint" section="wrist_1" parent="forearm_link" child="wrist_1_link"/>
    <xacro:chain_joint name="wrist_2_joint" section="wrist_2" parent="wrist_1_link" child="wrist_2_link"/>
    <xacro:chain_joint name="wrist_3_joint" section="wrist_3" parent="wrist_2_link" child="wrist_3_link"/>
    <xacro:fixed_joint name="wrist_3_link-ft_frame" parent="wrist_3_link" child="ft_frame" rpy="${pi} 0 0"/>
    <xacro:fixed_joint name="base_link-base_fixed_joint" parent="base_link" child="base" rpy="0 0 ${pi}"/>
    <xacro:fixed_joint name="wrist_3-flange" parent="wrist_3_link" child="flange" rpy="0 ${-pi/2.0} ${-pi/2.0}"/>
    <xacro:fixed_joint name="flange-tool0" parent="flange" child="tool0" rpy="${pi/2.0} 0 ${pi/2.0}"/>
  </xacro:macro>
</robot>
