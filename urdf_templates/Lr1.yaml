# Lr1: large revolute joint module; the +z socket is the rotating output flange
kind: module
description: "large revolute joint module; the +z socket is the rotating output flange"
size: large
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.175}
  "-x": {distance: 0.175}
  "+y": {distance: 0.175}
  "-y": {distance: 0.175}
  "+z": {distance: 0.175, actuated: revolute}
  "-z": {distance: 0.175}
joint:                      # limits of the actuated socket [rad], effort, velocity
  lower: -3.141592653589793
  upper: 3.141592653589793
  effort: 150.0
  velocity: 2.0
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 6.0
  com: [0.0, 0.0, -0.013210451]
  inertia: {ixx: 0.112429137, iyy: 0.112429137, izz: 0.117662916, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.35, 0.35, 0.3], xyz: [0.0, 0.0, -0.025], rgba: [0.22, 0.42, 0.78, 1.0]}
  - {shape: cylinder, radius: 0.13, length: 0.05, xyz: [0.0, 0.0, 0.15], rgba: [0.85, 0.85, 0.85, 1.0]}
