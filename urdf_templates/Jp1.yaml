# Jp1: large connector (large to large module), fastened to the translating socket of a prismatic module (Lp)
kind: connector
description: "large connector (large to large module); fastened to the translating socket of a prismatic module (Lp)"
joint: prismatic
joins: [large, large]
length: 0.0                 # connectors add no length between the mating faces
inertial:                   # in the connector frame (origin on the mating face, +z out of the socket)
  mass: 0.3
  com: [0.0, 0.0, 0.0]
  inertia: {ixx: 0.00109, iyy: 0.00109, izz: 0.00216}
geometry:                   # a thin ring straddling the mating faces
  - {shape: cylinder, radius: 0.12, length: 0.02, xyz: [0.0, 0.0, 0.0], rgba: [0.15, 0.15, 0.18, 1.0]}
