# ur5e: the nominal kinematics from Universal Robots' published DH parameters
# (d1, a2, a3, d4, d5, d6 = 0.1625, -0.425, -0.3922, 0.1333, 0.0997, 0.0996 m), as ur_description's layout
kinematics:
  shoulder:
    x: 0.0
    y: 0.0
    z: 0.1625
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
    x: -0.425
    y: 0.0
    z: 0.0
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_1:
    x: -0.3922
    y: 0.0
    z: 0.1333
    roll: 0.0
    pitch: 0.0
    yaw: 0.0
  wrist_2:
    x: 0.0
    y: -0.0997
    z: 0.0
    roll: 1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  wrist_3:
    x: 0.0
    y: 0.0996
    z: 0.0
    roll: -1.5707963267948966
    pitch: 0.0
    yaw: 0.0
  hash: dh_ur5e_nominal
