# The two-link arm model's parameters (Section 4 of the paper; arm_scenario.model.ArmModel),
# read by arm_scenario.spec: what the model, the scenario loader and the nodes' model.*
# parameters accept. The values themselves are the scenario's (scenarios/paper.yaml).
# Upper ends: larger values overflow the model terms p1..p5.
parameters:
  m1: {type: double, scenario: model.m1, description: "mass of link 1", unit: "kg",
       eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+6], lo_open: true}
  m2: {type: double, scenario: model.m2, description: "mass of link 2", unit: "kg",
       eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+6], lo_open: true}
  l1: {type: double, scenario: model.l1, description: "length of link 1", unit: "m",
       eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+3], lo_open: true}
  l2: {type: double, scenario: model.l2, description: "length of link 2", unit: "m",
       eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+3], lo_open: true}
  lc1: {type: double, scenario: model.lc1, description: "centre of mass of link 1 from joint 1",
        unit: "m", eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+3], lo_open: true}
  lc2: {type: double, scenario: model.lc2, description: "centre of mass of link 2 from joint 2",
        unit: "m", eq: "eqs. 1-2, section 4", range: [0.0, 1.0e+3], lo_open: true}
  I1: {type: double, scenario: model.I1, default: 0.0, unit: "kg m^2", eq: "eqs. 1-2, section 4",
       description: "inertia of link 1 about its centroid; absent: m1 l1^2 / 4",
       range: [0.0, 1.0e+9], lo_open: true}
  I2: {type: double, scenario: model.I2, default: 0.0, unit: "kg m^2", eq: "eqs. 1-2, section 4",
       description: "inertia of link 2 about its centroid; absent: m2 l2^2 / 4",
       range: [0.0, 1.0e+9], lo_open: true}
  g: {type: double, scenario: model.g, description: "gravity (along -z)", unit: "m/s^2",
      eq: "eqs. 1-2, section 4", range: [-1.0e+3, 1.0e+3]}
