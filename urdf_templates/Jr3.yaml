# Jr3: small connector (small to small module), fastened to the rotating socket of a revolute module (Lr)
kind: connector
description: "small connector (small to small module); fastened to the rotating socket of a revolute module (Lr)"
joint: revolute
joins: [small, small]
length: 0.0                 # connectors add no length between the mating faces
inertial:                   # in the connector frame (origin on the mating face, +z out of the socket)
  mass: 0.2
  com: [0.0, 0.0, 0.0]
  inertia: {ixx: 0.000506667, iyy: 0.000506667, izz: 0.001}
geometry:                   # a thin ring straddling the mating faces
  - {shape: cylinder, radius: 0.1, length: 0.02, xyz: [0.0, 0.0, 0.0], rgba: [0.15, 0.15, 0.18, 1.0]}
