# Lp2: small prismatic joint module; the +z socket translates (stroke 0 to 0.2 m), at 0.3375 m from the centre at zero stroke
kind: module
description: "small prismatic joint module; the +z socket translates (stroke 0 to 0.2 m), at 0.3375 m from the centre at zero stroke"
size: small
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.1375}
  "-x": {distance: 0.1375}
  "+y": {distance: 0.1375}
  "-y": {distance: 0.1375}
  "+z": {distance: 0.3375, actuated: prismatic}
  "-z": {distance: 0.1375}
joint:                      # limits of the actuated socket [m], effort, velocity
  lower: 0.0
  upper: 0.2
  effort: 300.0
  velocity: 0.5
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 3.5
  com: [0.0, 0.0, 0.018433138]
  inertia: {ixx: 0.058488409, iyy: 0.058488409, izz: 0.041691697, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.275, 0.275, 0.275], xyz: [0.0, 0.0, 0.0], rgba: [0.25, 0.62, 0.35, 1.0]}
  - {shape: cylinder, radius: 0.04, length: 0.18, xyz: [0.0, 0.0, 0.2275], rgba: [0.8, 0.8, 0.82, 1.0]}
  - {shape: cylinder, radius: 0.1, length: 0.02, xyz: [0.0, 0.0, 0.3275], rgba: [0.85, 0.85, 0.85, 1.0]}
