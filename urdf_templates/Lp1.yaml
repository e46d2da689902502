# Lp1: large prismatic joint module; the +z socket translates (stroke 0 to 0.2 m), at 0.175 m from the centre at zero stroke
kind: module
description: "large prismatic joint module; the +z socket translates (stroke 0 to 0.2 m), at 0.175 m from the centre at zero stroke"
size: large
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.175}
  "-x": {distance: 0.175}
  "+y": {distance: 0.175}
  "-y": {distance: 0.175}
  "+z": {distance: 0.175, actuated: prismatic}
  "-z": {distance: 0.175}
joint:                      # limits of the actuated socket [m], effort, velocity
  lower: 0.0
  upper: 0.2
  effort: 500.0
  velocity: 0.5
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 6.5
  com: [0.0, 0.0, -0.039727053]
  inertia: {ixx: 0.108650884, iyy: 0.108650884, izz: 0.127730087, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.35, 0.35, 0.25], xyz: [0.0, 0.0, -0.05], rgba: [0.25, 0.62, 0.35, 1.0]}
  - {shape: cylinder, radius: 0.05, length: 0.08, xyz: [0.0, 0.0, 0.115], rgba: [0.8, 0.8, 0.82, 1.0]}
  - {shape: cylinder, radius: 0.13, length: 0.02, xyz: [0.0, 0.0, 0.165], rgba: [0.85, 0.85, 0.85, 1.0]}
