# An IMPROV 6R arm in our keyed form: instances named, connections naming connectors.
# modcal aim2urdf examples/timor/improv_arm_keyed.yaml -o improv.urdf
name: improv_arm_keyed
moduleSet: IMPROV
modules: {base: "1", shoulder: "21", upper: "4", elbow: "22", fore: "5", wrist: "23", hand: "12"}
connections:
  - [base, base_out, shoulder, 21_proximal_connector]
  - [shoulder, 21_distal_connector, upper, 4_proximal_connector]
  - [upper, 4_distal_connector, elbow, 22_proximal_connector]
  - [elbow, 22_distal_connector, fore, 5_proximal_connector]
  - [fore, 5_distal_connector, wrist, 23_proximal_connector]
  - [wrist, 23_distal_connector, hand, 12_proximal_connector]
base: [base, base]
