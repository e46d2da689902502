# Lr2: small revolute joint module; the +z socket is the rotating output flange
kind: module
description: "small revolute joint module; the +z socket is the rotating output flange"
size: small
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.1375}
  "-x": {distance: 0.1375}
  "+y": {distance: 0.1375}
  "-y": {distance: 0.1375}
  "+z": {distance: 0.1375, actuated: revolute}
  "-z": {distance: 0.1375}
joint:                      # limits of the actuated socket [rad], effort, velocity
  lower: -3.141592653589793
  upper: 3.141592653589793
  effort: 60.0
  velocity: 3.0
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 3.0
  com: [0.0, 0.0, -0.010919542]
  inertia: {ixx: 0.034572215, iyy: 0.034572215, izz: 0.03630597, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.275, 0.275, 0.235], xyz: [0.0, 0.0, -0.02], rgba: [0.22, 0.42, 0.78, 1.0]}
  - {shape: cylinder, radius: 0.1, length: 0.04, xyz: [0.0, 0.0, 0.1175], rgba: [0.85, 0.85, 0.85, 1.0]}
