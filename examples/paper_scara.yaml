# Chen & Yang 1997, Example 2 (Fig. 8): a 7-module, 4-DOF SCARA-type manipulator, typed from the
# paper's AIM (rows v0..v6 = link modules, columns e1..e6 = joints; row 0 is the base).
# Joints e2 and e4 are virtual (Jv: fixed), e6 is the prismatic joint of the Lp2 module.
# Compile: modcal aim2urdf examples/paper_scara.yaml -o scara.urdf
name: paper_scara
links:  [Lr1, Lc1, Lr1, Lc1, Lr1, Lp2, Lc2]
joints: [Jr1, Jv1, Jr1, Jv1, Jr2, Jp3]
aim:
  - ["(z,-y)", 0,       0,        0,         0,        0]
  - ["(-x,y)", "(z,y)", 0,        0,         0,        0]
  - [0,        "(-y,x)", "(z,x)", 0,         0,        0]
  - [0,        0,       "(-z,x)", "(y,z)",   0,        0]
  - [0,        0,       0,        "(-x,-z)", "(z,x)",  0]
  - [0,        0,       0,        0,         "(-z,x)", "(z,x)"]
  - [0,        0,       0,        0,         0,        "(-z,x)"]
