# The kit's chain R-J-C-V-R-J-C-V-R-J-C with the instances in order 2.
# R: Lr1 revolute modules, C: Lc1 cubes, J: Jr1 connectors, V: Jv1 fixed connectors; serials name the
# physical instances, so the same instance keeps its errors in every assembly.
name: order2
modules:
  r0: {type: Lr1, serial: R-001}
  c0: {type: Lc1, serial: C-003}
  r1: {type: Lr1, serial: R-002}
  c1: {type: Lc1, serial: C-001}
  r2: {type: Lr1, serial: R-003}
  c2: {type: Lc1, serial: C-002}
connections:
- name: j1
  type: Jr1
  serial: J-002
  ports: {r0: '(z,x)', c0: '(-z,x)'}
- name: v1
  type: Jv1
  serial: V-001
  ports: {c0: '(y,z)', r1: '(-z,x)'}
- name: j2
  type: Jr1
  serial: J-001
  ports: {r1: '(z,x)', c1: '(-z,x)'}
- name: v2
  type: Jv1
  serial: V-002
  ports: {c1: '(y,z)', r2: '(-z,x)'}
- name: j3
  type: Jr1
  serial: J-003
  ports: {r2: '(z,x)', c2: '(-z,x)'}
