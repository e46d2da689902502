<?xml version="1.0"?>
<!-- A UR-style arm on a world link, as ur_description's ur.urdf.xacro places one:
     xacro ur_style.urdf.xacro ur_type:=ur5e [kinematics_params:=FILE] [tf_prefix:=PREFIX] -->
<robot xmlns:xacro="http://wiki.ros.org/xacro" name="ur_style">
  <xacro:arg name="ur_type" default="ur5e"/>
  <xacro:arg name="tf_prefix" default=""/>
  <xacro:arg name="kinematics_params" default="../config/$(arg ur_type)/default_kinematics.yaml"/>
  <xacro:include filename="ur_style_macro.xacro"/>
  <link name="world"/>
  <xacro:ur_style_arm prefix="$(arg tf_prefix)" parent="world" kinematics_file="$(arg kinematics_params)">
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </xacro:ur_style_arm>
</robot>
