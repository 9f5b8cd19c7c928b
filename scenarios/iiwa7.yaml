# Issue 17: a 7-DOF tracking task for pybullet_data's KUKA iiwa, in the
# scenario format extension of shared/spec/system.md "Additions to the contract".
# Task: every joint follows c_i + a_i sin(t) about a bent, non-singular pose
# c = [0, 0.5, 0, -1.2, 0, 0.8, 0] rad with a_i = 0.3 (axial joints 1,3,5,7)
# or 0.25 rad (bending joints 2,4,6), inside the URDF's position limits
# (+-2.97 / +-2.09 / +-3.05 rad). Reachable with the URDF's effort limits
# (300 N m every joint): the inverse dynamics along the reference need at
# most [0.8, 41, 1.9, 14.5, 0.4, 0.2, 0.0] N m (gravity dominates joints 2
# and 4; RigidBodyModel.inverse_dynamics over t in [0, 20] s at 10 ms).
# Bounds are the paper's kind (Section 4 of Lou, Wen, Shavetov 2025), about
# each joint's centre: position c_i - (a_i + 0.05) + 0.05 sin(5t) .. c_i +
# (a_i + 0.05) + 0.05 sin(t) (the reference stays >= 0.040 rad above lo and
# >= 0.1 rad below hi over the 20 s, sampled at 1 ms), velocity
# -1 + 0.5 cos(0.5t) .. 1 - 0.5 sin(0.5t) (>= 0.5 rad/s wide each side against
# a reference speed <= 0.3 rad/s), tracking
# +-(2.4 exp(-5t) + 0.1) as in the paper.
robot:
  urdf: kuka_iiwa/model.urdf          # a path, or a path inside pybullet_data
  joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4,
           lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
  g: 9.81
initial:                              # one value per joint; inside every bound at t = 0
  q: [0.1, 0.6, -0.1, -1.1, 0.1, 0.7, 0.1]
  dq: [0.2, 0.1, 0.2, 0.1, 0.2, 0.1, 0.2]
duration: 20.0
rate_hz: 1000                         # control rate = sim rate
reference:                            # one per joint
  - "0.3*sin(t)"
  - "0.5 + 0.25*sin(t)"
  - "0.3*sin(t)"
  - "-1.2 + 0.25*sin(t)"
  - "0.3*sin(t)"
  - "0.8 + 0.25*sin(t)"
  - "0.3*sin(t)"
# The paper's disturbance 0.5 sin(t) + 0.7 cos(t) [N m], scaled per joint to the
# joint's inertia (M_ii(q0) = 1.8, 2.7, 0.46, 0.54, 0.012, 0.0088, 0.001 kg m^2):
# unscaled it is M^-1 d = 689 rad/s^2 on joint 7 at t = 0, 30 times the
# paper's on its own arm; scaled, at most 3.3 rad/s^2 on every joint.
disturbance: ["0.5*sin(t) + 0.7*cos(t)", "0.5*sin(t) + 0.7*cos(t)",
              "0.2*(0.5*sin(t) + 0.7*cos(t))", "0.2*(0.5*sin(t) + 0.7*cos(t))",
              "0.02*(0.5*sin(t) + 0.7*cos(t))", "0.02*(0.5*sin(t) + 0.7*cos(t))",
              "0.002*(0.5*sin(t) + 0.7*cos(t))"]
constraints:
  position:
    lo: ["-0.35 + 0.05*sin(5*t)", "0.2 + 0.05*sin(5*t)", "-0.35 + 0.05*sin(5*t)",
         "-1.5 + 0.05*sin(5*t)", "-0.35 + 0.05*sin(5*t)", "0.5 + 0.05*sin(5*t)",
         "-0.35 + 0.05*sin(5*t)"]
    hi: ["0.35 + 0.05*sin(t)", "0.8 + 0.05*sin(t)", "0.35 + 0.05*sin(t)",
         "-0.9 + 0.05*sin(t)", "0.35 + 0.05*sin(t)", "1.1 + 0.05*sin(t)",
         "0.35 + 0.05*sin(t)"]
  velocity: {lo: "-1 + 0.5*cos(0.5*t)", hi: "1 - 0.5*sin(0.5*t)"}
  tracking: {lo: "-(2.4*exp(-5*t) + 0.1)", hi: "2.4*exp(-5*t) + 0.1"}
# RBF layout for n = 7 (issue 17, ftc_controller.core.rbf): a 3 x 3 grid per
# joint on its own (q_i, dq_i), 63 neurons (a full grid over [q, dq] would be
# 3^14 = 4.8 million); lo/hi as [q_1..q_7, dq_1..dq_7], the q box about each
# joint's centre. Width 0.3: |phi|^2 = 4.5 at the initial state (the paper's
# 81-neuron grid: 0.96), so eta |phi|^2, the step of eq. 18's weight update,
# stays near the paper's with the paper's eta. Measured offline (the first
# 20 ms): 5 x 5 per joint at width 1 (|phi|^2 = 75) leaves the velocity bound
# of joint 4 at 15 ms and diverges; 3 x 3 at width 0.3 keeps every bound.
rbf:
  layout: per_joint
  grid: [3, 3]
  lo: [-0.4, 0.2, -0.4, -1.5, -0.4, 0.5, -0.4, -1, -1, -1, -1, -1, -1, -1]
  hi: [0.4, 0.8, 0.4, -0.9, 0.4, 1.1, 0.4, 1, 1, 1, 1, 1, 1, 1]
  width: 0.3
controller:
  law: npftcsc
  preset: robust_1khz
  gains: {}
  options: {tau_limit: 300.0}      # the URDF's effort limit of every joint (the preset's is the two-link arm's)
