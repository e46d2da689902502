# Lc2: small cubic link module (0.275 m cube), six fixed sockets
kind: module
description: "small cubic link module (0.275 m cube), six fixed sockets"
size: small
sockets:                    # face: centre-to-socket distance [m]; the actuated socket says how it moves
  "+x": {distance: 0.1375}
  "-x": {distance: 0.1375}
  "+y": {distance: 0.1375}
  "-y": {distance: 0.1375}
  "+z": {distance: 0.1375}
  "-z": {distance: 0.1375}
inertial:                   # kg, m (module frame), kg m^2 about the centre of mass
  mass: 2.0
  com: [0.0, 0.0, 0.0]
  inertia: {ixx: 0.025208333, iyy: 0.025208333, izz: 0.025208333, ixy: 0.0, ixz: 0.0, iyz: 0.0}
geometry:                   # visual and collision shapes in the module frame (origin = module centre)
  - {shape: box, size: [0.275, 0.275, 0.275], xyz: [0.0, 0.0, 0.0], rgba: [0.62, 0.64, 0.66, 1.0]}
