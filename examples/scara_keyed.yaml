# The paper's SCARA (Example 2, examples/paper_scara.yaml) in the keyed form: named modules (in row
# order, the first is the base) and the connections (in column order), each with the port vector
# of both modules it joins. The URDF links and joints get these names; the geometry is the same.
name: scara_keyed
modules:
  base: Lr1          # v0: joint 1 turns about the base's +z socket
  column: Lc1        # v1
  shoulder: Lr1      # v2
  upper_arm: Lc1     # v3
  elbow: Lr1         # v4
  slide: Lp2         # v5: the vertical prismatic module
  tool: Lc2          # v6
connections:
  - {name: j1,       type: Jr1, ports: {base: "(z,-y)", column: "(-x,y)"}}
  - {name: mount1,   type: Jv1, ports: {column: "(z,y)", shoulder: "(-y,x)"}}
  - {name: j2,       type: Jr1, ports: {shoulder: "(z,x)", upper_arm: "(-z,x)"}}
  - {name: mount2,   type: Jv1, ports: {upper_arm: "(y,z)", elbow: "(-x,-z)"}}
  - {name: j3,       type: Jr2, ports: {elbow: "(z,x)", slide: "(-z,x)"}}
  - {name: j4,       type: Jp3, ports: {slide: "(z,x)", tool: "(-z,x)"}}
