# ur16e: the nominal kinematics from Universal Robots' published DH parameters
# (d1, a2, a3, d4, d5, d6 = 0.1807, -0.4784, -0.36, 0.17415, 0.11985, 0.11655 m), as ur_description's layout
kinematics:
  shoulder:
    x: 0.0
    y: 0.0
    z: 0.1807
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  upper_arm:
    x: 0.0
    y: 0.0
    z: 0.0
    roll: 1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  forearm:
    x: -0.4784
    y: 0.0
    z: 0.0
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_1:
    x: -0.36
    y: 0.0
    z: 0.17415
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_2:
    x: 0.0
    y: -0.11985
    z: 0.0
    roll: 1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  wrist_3:
    x: 0.0
    y: 0.11655
    z: 0.0
    roll: -1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  hash: dh_ur16e_nominal
