# ftc_controller's parameters (the schema as data; arm_scenario.spec reads it).
# Edit here, then: python -m ftc_controller.schema --write-docs
parameters:
  k1:
    type: double
    preset: true
    description: "observer finite-time gain: (k1/gamma) sig(D_hat)^p in xi'"
    unit: "1/s"
    eq: "eq. 6"
    range: [0.0, 10000.0]
    group: gains
  k2:
    type: double
    preset: true
    description: "virtual control gain: a = -k2 eps_e - eps_e' + eps2; zeta1' = -k2 zeta1 + ..."
    unit: "1/s"
    eq: "eqs. 13, 16"
    range: [0.0, 10000.0]
    lo_open: true
    group: gains
  k3:
    type: double
    preset: true
    description: "finite-time gain of zeta1: + k3 sig(v1)^p"
    unit: "1/s"
    eq: "eq. 13"
    range: [0.0, 10000.0]
    group: gains
  k4:
    type: double
    preset: true
    description: "torque gain on e2, and zeta2' = -k4 zeta2 + ..."
    unit: "1/s"
    eq: "eqs. 14, 17"
    range: [0.0, 10000.0]
    lo_open: true
    group: gains
  k5:
    type: double
    preset: true
    description: "finite-time gain of zeta2: + k5 sig(v2)^p"
    unit: "1/s"
    eq: "eq. 14"
    range: [0.0, 10000.0]
    group: gains
  k6:
    type: double
    preset: true
    description: "weight leakage: - k6 w_hat_i"
    unit: "1/s"
    eq: "eq. 18"
    range: [0.0, 10000.0]
    group: gains
  k7:
    type: double
    preset: true
    description: "finite-time weight leakage: - k7 sig(w_hat_i)^p (printed as a second 'k5')"
    unit: "1/s"
    eq: "eq. 18"
    range: [0.0, 10000.0]
    group: gains
  omega:
    type: double
    preset: true
    description: "command filter time constant: omega a_d' = -(a_d - a)"
    unit: "s"
    eq: "eq. 15"
    range: [0.0, 10.0]
    lo_open: true
    group: gains
  gamma:
    type: double
    preset: true
    description: "disturbance observer gain: D_hat = gamma (x2 - xi)"
    unit: "1/s"
    eq: "eq. 6"
    range: [0.0, 1000000.0]
    lo_open: true
    group: gains
  p:
    type: double
    preset: true
    description: "finite-time exponent of sig(x)^p = sign(x) |x|^p"
    eq: "eqs. 6, 13, 14, 18"
    notes: "p need not be a ratio of odd integers: the law uses the real odd root sig(x)^p = sign(x)|x|^p; p < 1 is what makes the convergence finite-time"
    range: [0.0, 1.0]
    lo_open: true
    hi_open: true
    group: gains
  eta:
    type: double
    preset: true
    description: "learning rate of the RBF weights"
    eq: "eq. 18"
    range: [0.0, 10000.0]
    group: gains
  filter:
    type: string
    preset: true
    choices: ["euler", "exact"]
    group: options
  inv_je_max:
    type: double
    preset: true
    eq: "section 4 (eps_e')"
    range: [0.0, .inf]
    lo_open: true
    group: options
  d_hat0:
    type: double array
    preset: true
    unit: "rad/s^2"
    eq: "eq. 6"
    range: [-1000000.0, 1000000.0]
    length: "joints|1"
    group: options
  tracking_map:
    type: bool
    preset: true
    eq: "Remark 10"
    group: options
  omega_rate:
    type: double
    preset: true
    eq: "eq. 15"
    range: [0.0, 10.0]
    group: options
  tau_limit:
    type: double array
    preset: true
    unit: "N m"
    eq: "eqs. 6, 17"
    range: [0.0, .inf]
    lo_open: true
    length: "joints|1"
    group: options
  elapsed_dt:
    type: bool
    preset: true
    eq: "eq. 6"
    group: options
  applied_torque:
    type: bool
    preset: true
    eq: "eq. 6"
    group: options
  margin_floor:
    type: double
    preset: true
    eq: "eq. 7"
    range: [0.0, 0.01]
    lo_open: true
    hi_open: true
    group: options
  joints:
    type: string array
    default: ["joint1", "joint2"]
    description: "joint names, in the order of the model (joint 1 at the base); data[i] of a command is the torque of joints[i]"
    read_only: true
    group: robot
  robot_description:
    type: string
    default: ""
    description: "URDF text of the arm (as the simulator publishes it on /robot_description): the law's M(q) from it (pinocchio), its joints matched to joints by name, any number of them (issue 17); '' = the model from robot_description_topic if that is set, else the two-link model of the model.* parameters"
    eq: "Assumption 3, eqs. 1-2"
    read_only: true
    group: robot
  robot_description_topic:
    type: string
    default: ""
    description: "with robot_description '': the topic to take the URDF from (std_msgs/String, reliable, transient local, depth 1, as robot_state_publisher and arm_sim publish it), e.g. /robot_description. The controller starts unconfigured and does not engage (no /joint_states subscription, no command, parameter requests refused, a warning every 5 s says why) until the first URDF that gives a model, built as from robot_description (joints matched by name); a bad URDF is refused with the reason and the controller waits for another; the model is then fixed (a different text is ignored). '' = not used (the model from the parameters)"
    eq: "Assumption 3, eqs. 1-2"
    read_only: true
    group: robot
  law:
    type: string
    scenario: controller.law
    description: "npftcsc: the paper's law; npcsc: the baseline (k1 = k3 = k5 = k7 = 0, no observer, identity tracking map)"
    eq: "sections 5-6 of control_law.md"
    choices: ["npftcsc", "npcsc"]
    group: law
  preset:
    type: string
    default: "robust_1khz"
    description: "named gain set; setting it sets its gains and options except those given in the same request"
    group: law
  rate_hz:
    type: double
    scenario: rate_hz
    description: "control rate the law discretises with (dt = 1/rate_hz): the rate of /joint_states"
    unit: "Hz"
    range: [1.0, 100000.0]
    group: law
  reference:
    type: string array
    scenario: reference
    description: "reference y_d(t), one expression per joint or one for all"
    unit: "rad"
    eq: "section 4"
    expression: true
    length: "joints|1"
    group: reference
  constraints.position.lo:
    type: string array
    scenario: constraints.position.lo
    description: "lower bound of the joint position, one expression per joint or one for all"
    unit: "rad"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  constraints.position.hi:
    type: string array
    scenario: constraints.position.hi
    description: "upper bound of the joint position, one expression per joint or one for all"
    unit: "rad"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  constraints.velocity.lo:
    type: string array
    scenario: constraints.velocity.lo
    description: "lower bound of the joint velocity, one expression per joint or one for all"
    unit: "rad/s"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  constraints.velocity.hi:
    type: string array
    scenario: constraints.velocity.hi
    description: "upper bound of the joint velocity, one expression per joint or one for all"
    unit: "rad/s"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  constraints.tracking.lo:
    type: string array
    scenario: constraints.tracking.lo
    description: "lower bound of the tracking error e1 (mapped coordinates, Remark 10), one expression per joint or one for all"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  constraints.tracking.hi:
    type: string array
    scenario: constraints.tracking.hi
    description: "upper bound of the tracking error e1 (mapped coordinates, Remark 10), one expression per joint or one for all"
    eq: "eq. 3"
    expression: true
    length: "joints|1"
    group: constraints
  check_horizon:
    type: double
    default: 60.0
    description: "horizon of the up-front check of the reference and the bounds: on [t, t + check_horizon] (t the latest state's stamp, 0 at start-up; a 1 ms grid) every value and time derivative must be finite, without a pole (of odd or even order) between grid points, lo < hi for every pair and the reference strictly inside the position bounds, or the set is refused; 0 disables"
    unit: "s"
    eq: "control_law.md sections 2, 4"
    notes: "a 60 s horizon takes about 15 ms per request or start-up for the paper's signals (measured; it grows linearly with the horizon, and with the number of steps in which a signal's derivative changes sign: several times that for sin(3000*t))"
    range: [0.0, 600.0]
    group: constraints
  rbf.grid:
    type: integer array
    scenario: rbf.grid
    description: "RBF centres per input dimension of Z = [q, q'] (a full grid: 81 neurons)"
    eq: "eq. 4"
    range: [1, 15]
    length: "state"
    group: rbf
  rbf.lo:
    type: double array
    scenario: rbf.lo
    description: "lower corner of the box the RBF grid spans"
    unit: "rad, rad/s"
    eq: "eq. 4"
    length: "state"
    group: rbf
  rbf.hi:
    type: double array
    scenario: rbf.hi
    description: "upper corner of the box the RBF grid spans"
    unit: "rad, rad/s"
    eq: "eq. 4"
    length: "state"
    group: rbf
  rbf.width:
    type: double
    scenario: rbf.width
    description: "common width b_j of every Gaussian"
    eq: "eq. 4"
    range: [0.0, 1000.0]
    lo_open: true
    group: rbf
  rbf.layout:
    type: string
    default: "grid"
    description: "'grid': a full grid over Z = [q, q'] (the paper's); 'per_joint': a grid per joint on its own (q_i, q_i'), n x grid neurons, rbf.grid then has 2 entries and rbf.lo/hi 2 or 2 x joints (ftc_controller.core.rbf)"
    eq: "eq. 4"
    choices: ["grid", "per_joint"]
    group: rbf
  torque_limit:
    type: double array
    default: [60.0, 30.0]
    description: "saturation of the published torque, per joint (counted and flagged when hit); the default is the simulator's actuator limit (arm_sim torque_limit), which the robust_1khz preset also gives the law as tau_limit"
    unit: "N m"
    range: [0.0, 10000.0]
    lo_open: true
    length: "joints"
    group: robot
  stale_timeout:
    type: double
    default: 0.5
    description: "wall-clock gap of /joint_states after which the controller disengages; the next state re-initialises the estimates"
    unit: "s"
    range: [0.0, 3600.0]
    lo_open: true
    group: robot
  realtime_priority:
    type: integer
    default: 50
    description: "SCHED_FIFO priority (1-99) of the executor's thread (the loop's callback) and the Fast DDS threads, with memory locked, when the OS permits (a refusal is logged: thread, call, errno; normal scheduling); 50 as ros2_control's controller_manager; 0 keeps the normal scheduler (ftc_runtime.realtime)"
    range: [0, 99]
    read_only: true
    group: robot
  use_sim_time:
    type: bool
    default: true
    description: "the node's ROS clock reads sim time, taken where sim_time_source says (declared by rclpy; the node makes true its default)"
    rclpy: true
    group: robot
  sim_time_source:
    type: string
    default: "joint_states"
    description: "where the ROS clock takes sim time from when use_sim_time is true. joint_states: the header stamp of the latest /joint_states state, set on the 10 Hz watch and just before each parameter request (so a ParameterEvent is stamped with the sim time of the last state); no /clock subscription, so no second wake-up per step at 1 kHz. clock: subscribe /clock (rclpy's TimeSource, read from the serialised message). The law steps on the state stamps either way"
    choices: ["joint_states", "clock"]
    group: robot
  model.m1:
    type: double
    scenario: model.m1
    description: "mass of link 1: the model of M(q) the law uses (Assumption 3)"
    unit: "kg"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.m2:
    type: double
    scenario: model.m2
    description: "mass of link 2: the model of M(q) the law uses (Assumption 3)"
    unit: "kg"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.l1:
    type: double
    scenario: model.l1
    description: "length of link 1: the model of M(q) the law uses (Assumption 3)"
    unit: "m"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.l2:
    type: double
    scenario: model.l2
    description: "length of link 2: the model of M(q) the law uses (Assumption 3)"
    unit: "m"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.lc1:
    type: double
    scenario: model.lc1
    description: "centre of mass of link 1 from joint 1 (not printed; l/2): the model of M(q) the law uses (Assumption 3)"
    unit: "m"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.lc2:
    type: double
    scenario: model.lc2
    description: "centre of mass of link 2 from joint 2 (not printed; l/2): the model of M(q) the law uses (Assumption 3)"
    unit: "m"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    lo_open: true
    read_only: true
    group: model
  model.I1:
    type: double
    scenario: model.I1
    default: 0.0
    description: "inertia of link 1; 0 = m1 l1^2 / 4 as printed: the model of M(q) the law uses (Assumption 3)"
    unit: "kg m^2"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    read_only: true
    group: model
  model.I2:
    type: double
    scenario: model.I2
    default: 0.0
    description: "inertia of link 2; 0 = m2 l2^2 / 4 as printed: the model of M(q) the law uses (Assumption 3)"
    unit: "kg m^2"
    eq: "eqs. 1-2, section 4"
    range: [0.0, 1000.0]
    read_only: true
    group: model
  model.g:
    type: double
    scenario: model.g
    description: "gravity: the model of M(q) the law uses (Assumption 3)"
    unit: "m/s^2"
    eq: "eqs. 1-2, section 4"
    range: [-100.0, 100.0]
    read_only: true
    group: model
  supervisor.enabled:
    type: bool
    default: true
    description: "the supervisor between the law and the wire (docs/supervisor.md): the paper's law only strictly inside its bounds with a funnel re-planned at every engagement (Remark 10), the recovery law outside; false: the law alone, as before issue 15"
    group: supervisor
  supervisor.exit_margin:
    type: double
    default: 0.01
    description: "the law is left when a position or velocity margin (fraction of the bound's width) falls below this, now or lookahead states on"
    range: [0.0, 0.5]
    group: supervisor
  supervisor.enter_margin:
    type: double
    default: 0.05
    description: "the law is engaged again once every margin is at least this (fraction of the width) for dwell seconds; > exit_margin"
    range: [0.0, 0.5]
    group: supervisor
  supervisor.dwell:
    type: double
    default: 0.1
    description: "time every margin must stay above enter_margin before the recovery law hands over"
    unit: "s"
    range: [0.0, 60.0]
    group: supervisor
  supervisor.gap_timeout:
    type: double
    default: 0.1
    description: "a gap of the state stamps longer than this restarts the law (inside) or starts a recovery"
    unit: "s"
    range: [0.0, 60.0]
    lo_open: true
    group: supervisor
  supervisor.max_recoveries:
    type: integer
    default: 5
    description: "more recoveries than this within recovery_window: holding (the recovery law on the clipped reference) for hold_time"
    range: [0, 1000000]
    group: supervisor
  supervisor.recovery_window:
    type: double
    default: 10.0
    description: "window of the recovery budget"
    unit: "s"
    range: [0.0, 3600.0]
    group: supervisor
  supervisor.hold_time:
    type: double
    default: 1.0
    description: "how long holding lasts once the recovery budget is spent"
    unit: "s"
    range: [0.0, 3600.0]
    group: supervisor
  supervisor.lookahead:
    type: double
    default: 2.0
    description: "the margins are also checked this many states on, at the trend of the last two states"
    range: [0.0, 100.0]
    group: supervisor
  recovery.kp:
    type: double
    default: 4.0
    description: "position-loop gain of the recovery law (core.recovery: saturated PD+ with gravity compensation)"
    unit: "1/s"
    range: [0.0, 10000.0]
    lo_open: true
    group: supervisor
  recovery.kv:
    type: double
    default: 100.0
    description: "velocity-loop gain of the recovery law"
    unit: "1/s"
    range: [0.0, 100000.0]
    lo_open: true
    group: supervisor
  recovery.margin:
    type: double
    default: 0.1
    description: "the recovery law aims into the bounds shrunk by this fraction of their widths"
    range: [0.0, 0.49]
    group: supervisor
  recovery.d_max:
    type: double
    default: 1.0
    description: "disturbance bound per joint the braking curve keeps torque for (core.recovery.braking_decel: alpha from the torque_limit left after gravity and d_max)"
    unit: "N m"
    range: [0.0, 10000.0]
    group: supervisor
