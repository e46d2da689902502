# A six-joint arm of the catalog's modules: three large revolute modules (base, shoulder, elbow),
# then three small ones (the wrist), each turning a cube that carries the next module.
# modcal aim2urdf examples/modular_6r.yaml -o arm.urdf; its tool frame is flange_ee.
name: modular_6r
modules:
  base: Lr1
  c1: Lc1
  shoulder: Lr1
  c2: Lc1
  elbow: Lr1
  c3: Lc1
  wrist1: Lr2
  c4: Lc2
  wrist2: Lr2
  c5: Lc2
  wrist3: Lr2
  flange: Lc2
connections:
  - {name: j1, type: Jr1, ports: {base: "(z,x)", c1: "(-z,x)"}}
  - {name: m1, type: Jv1, ports: {c1: "(y,z)", shoulder: "(-z,x)"}}
  - {name: j2, type: Jr1, ports: {shoulder: "(z,x)", c2: "(-z,x)"}}
  - {name: m2, type: Jv1, ports: {c2: "(y,z)", elbow: "(-z,x)"}}
  - {name: j3, type: Jr1, ports: {elbow: "(z,x)", c3: "(-z,x)"}}
  - {name: m3, type: Jv2, ports: {c3: "(y,z)", wrist1: "(-z,x)"}}
  - {name: j4, type: Jr3, ports: {wrist1: "(z,x)", c4: "(-z,x)"}}
  - {name: m4, type: Jv3, ports: {c4: "(y,z)", wrist2: "(-z,x)"}}
  - {name: j5, type: Jr3, ports: {wrist2: "(z,x)", c5: "(-z,x)"}}
  - {name: m5, type: Jv3, ports: {c5: "(y,z)", wrist3: "(-z,x)"}}
  - {name: j6, type: Jr3, ports: {wrist3: "(z,x)", flange: "(-z,x)"}}
