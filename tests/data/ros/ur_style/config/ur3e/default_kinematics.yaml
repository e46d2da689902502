# ur3e: the nominal kinematics from Universal Robots' published DH parameters
# (d1, a2, a3, d4, d5, d6 = 0.15185, -0.24355, -0.2132, 0.13105, 0.08535, 0.0921 m), as ur_description's layout
kinematics:
  shoulder:
    x: 0.0
    y: 0.0
    z: 0.15185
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
    x: -0.24355
    y: 0.0
    z: 0.0
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_1:
    x: -0.2132
    y: 0.0
    z: 0.13105
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_2:
    x: 0.0
    y: -0.08535
    z: 0.0
    roll: 1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  wrist_3:
    x: 0.0
    y: 0.0921
    z: 0.0
    roll: -1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  hash: dh_ur3e_nominal
