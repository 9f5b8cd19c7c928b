# The paper's scenario (Lou, Wen, Shavetov 2025, Section 4), as data.
# Every tool reads it from here; format: shared/spec/system.md "Scenario files".
# lc1, lc2 are not printed in the paper: l/2 here; reproduce_paper.py --lc 1.0
# gives the reading that reaches the paper's control energy.
model: {m1: 2.3, m2: 0.8, l1: 1.0, l2: 1.0, lc1: 0.5, lc2: 0.5, g: 9.81}
initial: {q: [0.2, 0.1], dq: [0.4, 0.5]}
duration: 20.0
rate_hz: 1000            # control rate = sim rate
reference: ["0.5*sin(t)", "0.5*sin(t)"]
disturbance: ["0.5*sin(t) + 0.7*cos(t)", "0.5*cos(t) + 0.4*sin(t)"]
constraints:
  position: {lo: "-0.55 + 0.1*sin(5*t)", hi: "0.45 + 0.1*sin(t)"}
  velocity: {lo: "-1 + 0.5*cos(0.5*t)", hi: "1 - 0.5*sin(0.5*t)"}
  tracking: {lo: "-(2.4*exp(-5*t) + 0.1)", hi: "2.4*exp(-5*t) + 0.1"}
rbf: {grid: [3, 3, 3, 3], lo: [-1, -1, -1.5, -1.5], hi: [1, 1, 1.5, 1.5], width: 1.0}
controller: {law: npftcsc, preset: paper, gains: {}}   # gains override the preset
