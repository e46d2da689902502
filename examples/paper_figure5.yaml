# Chen & Yang 1997, Figure 5: a branched (tree) assembly of 8 modules and 7 joints rooted at v0.
# Branches: v0-v1, v0-v2-v4-v6 and v0-v3-v5-v7, so the compiled URDF has three end-effector
# frames v1_ee, v6_ee, v7_ee. The base v0 is a large prismatic module whose translating (+z)
# socket drives joint e1 (Jp2, an adapter to the small cube v1). The paper gives no centre
# distances for this robot; the catalog's module dimensions are used.
name: paper_figure5
links:  [Lp1, Lc2, Lr1, Lr1, Lc1, Lp2, Lc2, Lc2]
joints: [Jp2, Jv1, Jv1, Jr1, Jr2, Jv2, Jp3]
aim:
  - ["(z,x)",  "(x,y)",  "(-x,y)", 0,       0,        0,         0]
  - ["(-z,x)", 0,        0,        0,       0,        0,         0]
  - [0,        "(-y,x)", 0,        "(z,x)", 0,        0,         0]
  - [0,        0,        "(-x,y)", 0,       "(z,-x)", 0,         0]
  - [0,        0,        0,        "(x,z)", 0,        "(-x,-z)", 0]
  - [0,        0,        0,        0,       "(-x,y)", 0,         "(z,y)"]
  - [0,        0,        0,        0,       0,        "(x,-z)",  0]
  - [0,        0,        0,        0,       0,        0,         "(x,z)"]
