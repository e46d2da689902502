# Chen & Yang 1997, Example 1 (Fig. 7): a 3-module, 2-DOF manipulator, typed from the paper's AIM.
# Rows are link modules (row 0 is the base), columns are joints; entries are port vectors or 0.
# Compile: modcal aim2urdf examples/paper_example1.yaml -o example1.urdf
name: paper_example1
links:  [Lr1 (base), Lr1, Lc2]     # the AIM's last column
joints: [Jr1, Jr2]                 # the AIM's last row
aim:
  - ["(z,x)",  0]
  - ["(-x,y)", "(z,y)"]
  - [0,        "(-z,x)"]
