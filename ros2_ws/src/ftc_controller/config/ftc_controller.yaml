# Defaults of the ftc_controller node: generated from ftc_controller/parameters.yaml by
#   python -m ftc_controller.schema --write-docs
# (do not edit; a test fails when this file is stale). Start with
#   ftc_controller --ros-args --params-file <this file or a copy>
# A copy may keep only the parameters it changes. See doc/parameters.md.
ftc_controller:
  ros__parameters:
    # observer finite-time gain: (k1/gamma) sig(D_hat)^p in xi' [1/s] (eq. 6); 0.0 <= k1 <= 10000.0
    k1: 0.1
    # virtual control gain: a = -k2 eps_e - eps_e' + eps2; zeta1' = -k2 zeta1 + ... [1/s] (eqs. 13, 16); 0.0 < k2 <= 10000.0
    k2: 5.0
    # finite-time gain of zeta1: + k3 sig(v1)^p [1/s] (eq. 13); 0.0 <= k3 <= 10000.0
    k3: 5.0
    # torque gain on e2, and zeta2' = -k4 zeta2 + ... [1/s] (eqs. 14, 17); 0.0 < k4 <= 10000.0
    k4: 2.0
    # finite-time gain of zeta2: + k5 sig(v2)^p [1/s] (eq. 14); 0.0 <= k5 <= 10000.0
    k5: 2.0
    # weight leakage: - k6 w_hat_i [1/s] (eq. 18); 0.0 <= k6 <= 10000.0
    k6: 2.0
    # finite-time weight leakage: - k7 sig(w_hat_i)^p (printed as a second 'k5') [1/s] (eq. 18); 0.0 <= k7 <= 10000.0
    k7: 1.0
    # command filter time constant: omega a_d' = -(a_d - a) [s] (eq. 15); 0.0 < omega <= 10.0
    omega: 0.01
    # disturbance observer gain: D_hat = gamma (x2 - xi) [1/s] (eq. 6); 0.0 < gamma <= 1000000.0
    gamma: 100.0
    # finite-time exponent of sig(x)^p = sign(x) |x|^p (eqs. 6, 13, 14, 18); 0.0 < p < 1.0
    p: 0.6
    # learning rate of the RBF weights (eq. 18); 0.0 <= eta <= 10000.0
    eta: 10.0
    # discretisation of the command filter, eq. 15: 'euler' (paper: a_d += dt (a - a_d)/omega, and a_d' = (a - a_d)/omega in eq. 17) or 'exact' (a_d += (a - a_d)(1 - e^(-dt/omega)), the exact step for a held a, and a_d' = that increment / dt in eq. 17)
    filter: "euler"
    # cap on 1/Je, the inverse Jacobian of the tracking map in eps_e' (section 4); inf = no cap (paper) (section 4 (eps_e')); 0.0 < inv_je_max
    inv_je_max: 3.0
    # initial observer estimate D_hat(0), one value for all joints or one per joint: xi(0) = q'(0) - D_hat0/gamma (paper: 0) [rad/s^2] (eq. 6); -1000000.0 <= d_hat0[i] <= 1000000.0
    d_hat0: [0.0]
    # NPFTCSC with the prescribed tracking-error map of Remark 10 (paper); false: eps_e = e1 (Je = 1, Phie_t = 0), observer and finite-time terms kept (Remark 10)
    tracking_map: true
    # kappa > 0: stretch eq. 15's time constant per joint to omega_k = max(omega, J2 dt / (kappa J1 Je)), so that the command filter's fast mode (rate J2 / (J1 Je omega)) keeps rate x dt <= kappa at the control period (core.discrete, issue 7); 0 = the constant omega (paper) (eq. 15); 0.0 <= omega_rate <= 10.0
    omega_rate: 0.15
    # the law's own torque limit per joint [N m] (one value or one per joint): the torque is clipped inside the law and the observer of eq. 6 integrates M^-1 of the clipped torque (no windup when the actuator saturates); inf = none (paper) [N m] (eqs. 6, 17); 0.0 < tau_limit[i]
    tau_limit: [60.0, 30.0]
    # true: the observer of eq. 6 is integrated over the time that really elapsed between two answered measurements (their stamps), not over the nominal period, so a skipped or late JointState does not corrupt D_hat (issue 7); false = forward Euler over the period (paper) (eq. 6)
    elapsed_dt: true
    # true: the observer of eq. 6 integrates M^-1 of the torque the plant reports as applied over the last step (JointState.effort: after the actuator's saturation, a command timeout, or a command that came after the step began) instead of the torque the law computed; false = the law's own torque (paper) (eq. 6)
    applied_torque: true
    # floor of the map margins x - lo, hi - x as a fraction of the bound width (numerical guard, counted when hit; not in the paper) (eq. 7); 0.0 < margin_floor < 0.01
    margin_floor: 1.0e-09
    # joint names, in the order of the model (joint 1 at the base); data[i] of a command is the torque of joints[i]; read-only
    joints: ["joint1", "joint2"]
    # URDF text of the arm (as the simulator publishes it on /robot_description): the law's M(q) from it (pinocchio), its joints matched to joints by name, any number of them (issue 17); '' = the model from robot_description_topic if that is set, else the two-link model of the model.* parameters (Assumption 3, eqs. 1-2); read-only
    robot_description: ""
    # with robot_description '': the topic to take the URDF from (std_msgs/String, reliable, transient local, depth 1, as robot_state_publisher and arm_sim publish it), e.g. /robot_description. The controller starts unconfigured and does not engage (no /joint_states subscription, no command, parameter requests refused, a warning every 5 s says why) until the first URDF that gives a model, built as from robot_description (joints matched by name); a bad URDF is refused with the reason and the controller waits for another; the model is then fixed (a different text is ignored). '' = not used (the model from the parameters) (Assumption 3, eqs. 1-2); read-only
    robot_description_topic: ""
    # npftcsc: the paper's law; npcsc: the baseline (k1 = k3 = k5 = k7 = 0, no observer, identity tracking map) (sections 5-6 of control_law.md)
    law: "npftcsc"
    # named gain set; setting it sets its gains and options except those given in the same request
    preset: "robust_1khz"
    # control rate the law discretises with (dt = 1/rate_hz): the rate of /joint_states [Hz]; 1.0 <= rate_hz <= 100000.0
    rate_hz: 1000.0
    # reference y_d(t), one expression per joint or one for all [rad] (section 4)
    reference: ["0.5*sin(t)", "0.5*sin(t)"]
    constraints:
      position:
        # lower bound of the joint position, one expression per joint or one for all [rad] (eq. 3)
        lo: ["-0.55 + 0.1*sin(5*t)"]
        # upper bound of the joint position, one expression per joint or one for all [rad] (eq. 3)
        hi: ["0.45 + 0.1*sin(t)"]
      velocity:
        # lower bound of the joint velocity, one expression per joint or one for all [rad/s] (eq. 3)
        lo: ["-1 + 0.5*cos(0.5*t)"]
        # upper bound of the joint velocity, one expression per joint or one for all [rad/s] (eq. 3)
        hi: ["1 - 0.5*sin(0.5*t)"]
      tracking:
        # lower bound of the tracking error e1 (mapped coordinates, Remark 10), one expression per joint or one for all (eq. 3)
        lo: ["-(2.4*exp(-5*t) + 0.1)"]
        # upper bound of the tracking error e1 (mapped coordinates, Remark 10), one expression per joint or one for all (eq. 3)
        hi: ["2.4*exp(-5*t) + 0.1"]
    # horizon of the up-front check of the reference and the bounds: on [t, t + check_horizon] (t the latest state's stamp, 0 at start-up; a 1 ms grid) every value and time derivative must be finite, without a pole (of odd or even order) between grid points, lo < hi for every pair and the reference strictly inside the position bounds, or the set is refused; 0 disables [s] (control_law.md sections 2, 4); 0.0 <= check_horizon <= 600.0
    check_horizon: 60.0
    rbf:
      # RBF centres per input dimension of Z = [q, q'] (a full grid: 81 neurons) (eq. 4); 1 <= rbf.grid[i] <= 15
      grid: [3, 3, 3, 3]
      # lower corner of the box the RBF grid spans [rad, rad/s] (eq. 4)
      lo: [-1.0, -1.0, -1.5, -1.5]
      # upper corner of the box the RBF grid spans [rad, rad/s] (eq. 4)
      hi: [1.0, 1.0, 1.5, 1.5]
      # common width b_j of every Gaussian (eq. 4); 0.0 < rbf.width <= 1000.0
      width: 1.0
      # 'grid': a full grid over Z = [q, q'] (the paper's); 'per_joint': a grid per joint on its own (q_i, q_i'), n x grid neurons, rbf.grid then has 2 entries and rbf.lo/hi 2 or 2 x joints (ftc_controller.core.rbf) (eq. 4)
      layout: "grid"
    # saturation of the published torque, per joint (counted and flagged when hit); the default is the simulator's actuator limit (arm_sim torque_limit), which the robust_1khz preset also gives the law as tau_limit [N m]; 0.0 < torque_limit[i] <= 10000.0
    torque_limit: [60.0, 30.0]
    # wall-clock gap of /joint_states after which the controller disengages; the next state re-initialises the estimates [s]; 0.0 < stale_timeout <= 3600.0
    stale_timeout: 0.5
    # SCHED_FIFO priority (1-99) of the executor's thread (the loop's callback) and the Fast DDS threads, with memory locked, when the OS permits (a refusal is logged: thread, call, errno; normal scheduling); 50 as ros2_control's controller_manager; 0 keeps the normal scheduler (ftc_runtime.realtime); 0 <= realtime_priority <= 99; read-only
    realtime_priority: 50
    # the node's ROS clock reads sim time, taken where sim_time_source says (declared by rclpy; the node makes true its default)
    use_sim_time: true
    # where the ROS clock takes sim time from when use_sim_time is true. joint_states: the header stamp of the latest /joint_states state, set on the 10 Hz watch and just before each parameter request (so a ParameterEvent is stamped with the sim time of the last state); no /clock subscription, so no second wake-up per step at 1 kHz. clock: subscribe /clock (rclpy's TimeSource, read from the serialised message). The law steps on the state stamps either way
    sim_time_source: "joint_states"
    model:
      # mass of link 1: the model of M(q) the law uses (Assumption 3) [kg] (eqs. 1-2, section 4); 0.0 < model.m1 <= 1000.0; read-only
      m1: 2.3
      # mass of link 2: the model of M(q) the law uses (Assumption 3) [kg] (eqs. 1-2, section 4); 0.0 < model.m2 <= 1000.0; read-only
      m2: 0.8
      # length of link 1: the model of M(q) the law uses (Assumption 3) [m] (eqs. 1-2, section 4); 0.0 < model.l1 <= 1000.0; read-only
      l1: 1.0
      # length of link 2: the model of M(q) the law uses (Assumption 3) [m] (eqs. 1-2, section 4); 0.0 < model.l2 <= 1000.0; read-only
      l2: 1.0
      # centre of mass of link 1 from joint 1 (not printed; l/2): the model of M(q) the law uses (Assumption 3) [m] (eqs. 1-2, section 4); 0.0 < model.lc1 <= 1000.0; read-only
      lc1: 0.5
      # centre of mass of link 2 from joint 2 (not printed; l/2): the model of M(q) the law uses (Assumption 3) [m] (eqs. 1-2, section 4); 0.0 < model.lc2 <= 1000.0; read-only
      lc2: 0.5
      # inertia of link 1; 0 = m1 l1^2 / 4 as printed: the model of M(q) the law uses (Assumption 3) [kg m^2] (eqs. 1-2, section 4); 0.0 <= model.I1 <= 1000.0; read-only
      I1: 0.0
      # inertia of link 2; 0 = m2 l2^2 / 4 as printed: the model of M(q) the law uses (Assumption 3) [kg m^2] (eqs. 1-2, section 4); 0.0 <= model.I2 <= 1000.0; read-only
      I2: 0.0
      # gravity: the model of M(q) the law uses (Assumption 3) [m/s^2] (eqs. 1-2, section 4); -100.0 <= model.g <= 100.0; read-only
      g: 9.81
    supervisor:
      # the supervisor between the law and the wire (docs/supervisor.md): the paper's law only strictly inside its bounds with a funnel re-planned at every engagement (Remark 10), the recovery law outside; false: the law alone, as before issue 15
      enabled: true
      # the law is left when a position or velocity margin (fraction of the bound's width) falls below this, now or lookahead states on; 0.0 <= supervisor.exit_margin <= 0.5
      exit_margin: 0.01
      # the law is engaged again once every margin is at least this (fraction of the width) for dwell seconds; > exit_margin; 0.0 <= supervisor.enter_margin <= 0.5
      enter_margin: 0.05
      # time every margin must stay above enter_margin before the recovery law hands over [s]; 0.0 <= supervisor.dwell <= 60.0
      dwell: 0.1
      # a gap of the state stamps longer than this restarts the law (inside) or starts a recovery [s]; 0.0 < supervisor.gap_timeout <= 60.0
      gap_timeout: 0.1
      # more recoveries than this within recovery_window: holding (the recovery law on the clipped reference) for hold_time; 0 <= supervisor.max_recoveries <= 1000000
      max_recoveries: 5
      # window of the recovery budget [s]; 0.0 <= supervisor.recovery_window <= 3600.0
      recovery_window: 10.0
      # how long holding lasts once the recovery budget is spent [s]; 0.0 <= supervisor.hold_time <= 3600.0
      hold_time: 1.0
      # the margins are also checked this many states on, at the trend of the last two states; 0.0 <= supervisor.lookahead <= 100.0
      lookahead: 2.0
    recovery:
      # position-loop gain of the recovery law (core.recovery: saturated PD+ with gravity compensation) [1/s]; 0.0 < recovery.kp <= 10000.0
      kp: 4.0
      # velocity-loop gain of the recovery law [1/s]; 0.0 < recovery.kv <= 100000.0
      kv: 100.0
      # the recovery law aims into the bounds shrunk by this fraction of their widths; 0.0 <= recovery.margin <= 0.49
      margin: 0.1
      # disturbance bound per joint the braking curve keeps torque for (core.recovery.braking_decel: alpha from the torque_limit left after gravity and d_max) [N m]; 0.0 <= recovery.d_max <= 10000.0
      d_max: 1.0
