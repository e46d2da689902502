# The nominal joint origins of arm.urdf.xacro, in the layout modcal's --xacro-overlay writes
# (m, rad; URDF rpy): give the calibrated file instead with origins:=FILE.
joints:
  base_to_column: {xyz: "0 0 0.05", rpy: "0 0 0"}
  pan: {xyz: "0 0 0.25", rpy: "0 0 0"}
  lift: {xyz: "0 0.08 0.1", rpy: "-1.5707963267948966 0 0"}
  elbow: {xyz: "0.4 0 0", rpy: "0 0 0"}
  wrist: {xyz: "0.3 0 -0.05", rpy: "0 1.5707963267948966 0"}
  tool_mount: {xyz: "0 0 0.12", rpy: "0 0 0.7853981633974483"}
