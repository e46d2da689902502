# Lc1: large cubic link module (0.35 m cube), six fixed sockets
kind: module
description: "large cubic link module (0.35 m cube), six fixed sockets"
size: large
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.175}
  "-x": {distance: 0.175}
  "+y": {distance: 0.175}
  "-y": {distance: 0.175}
  "+z": {distance: 0.175}
  "-z": {distance: 0.175}
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 4.0
  com: [0.0, 0.0, 0.0]
  inertia: {ixx: 0.081666667, iyy: 0.081666667, izz: 0.081666667, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.35, 0.35, 0.35], xyz: [0.0, 0.0, 0.0], rgba: [0.62, 0.64, 0.66, 1.0]}
