# What the law's core (LawConfig) accepts for each gain: wider than the node's parameter
# ranges (ftc_controller/parameters.yaml, which must lie inside these; a test checks),
# because studies and batches run the core with gains a node refuses (k2 = 0, p = 1).
# Read by arm_scenario.spec; ftc_controller.core.gain_specs checks through it.
parameters:
  k1: {type: double, default: 0.0, range: [0.0, .inf], description: "observer finite-time gain", eq: "eq. 6"}
  k2: {type: double, default: 0.0, range: [0.0, .inf], description: "virtual control gain", eq: "eqs. 13, 16"}
  k3: {type: double, default: 0.0, range: [0.0, .inf], description: "finite-time gain of zeta1", eq: "eq. 13"}
  k4: {type: double, default: 0.0, range: [0.0, .inf], description: "torque gain on e2", eq: "eqs. 14, 17"}
  k5: {type: double, default: 0.0, range: [0.0, .inf], description: "finite-time gain of zeta2", eq: "eq. 14"}
  k6: {type: double, default: 0.0, range: [0.0, .inf], description: "weight leakage", eq: "eq. 18"}
  k7: {type: double, default: 0.0, range: [0.0, .inf], description: "finite-time weight leakage", eq: "eq. 18"}
  omega: {type: double, default: 0.0, range: [0.0, .inf], lo_open: true, description: "command filter time constant", eq: "eq. 15"}
  gamma: {type: double, default: 0.0, range: [0.0, .inf], lo_open: true, description: "disturbance observer gain", eq: "eq. 6"}
  p: {type: double, default: 0.0, range: [0.0, 1.0], lo_open: true, description: "finite-time exponent", eq: "eqs. 6, 13, 14, 18"}
  eta: {type: double, default: 0.0, range: [0.0, .inf], description: "learning rate of the RBF weights", eq: "eq. 18"}
