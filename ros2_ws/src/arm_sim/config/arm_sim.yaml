# Defaults of the arm_sim node (the schema is arm_sim/params.py; a test keeps this file equal
# to it). Use: python -m arm_sim.node --ros-args --params-file arm_sim.yaml
arm_sim:
  ros__parameters:
    joints: ["joint1", "joint2"]
    rate_hz: 1000.0              # physics and JointState rate [Hz]
    clock: "realtime"            # realtime | lockstep
    command_timeout: 0.1         # [s] zero torque after this long without a valid command (sim steps); 0 disables
    lockstep_timeout: 0.5        # [s] lockstep: step with the held command after this; 0 = wait forever
    wait_for_controller: 10.0    # [s] wait for a matched controller before state 0; 0 = start at once
    wait_for_start: false        # true: start only on a call of /arm_sim/start (the launcher's signal)
    wait_for_readers: 1          # matched /joint_states readers needed before state 0 (2: + a recorder)
    first_answer_timeout: 0.25   # [s] realtime: clock starts at the answer to state 0 or after this
    # d(t) of Section 4 of the paper [N m], added to the commanded torque (not in `effort`)
    disturbance: ["0.5*sin(t) + 0.7*cos(t)", "0.5*cos(t) + 0.4*sin(t)"]
    initial:
      q: [0.2, 0.1]              # [rad]
      dq: [0.4, 0.5]             # [rad/s]
    torque_limit: [60.0, 30.0]   # [N m] actuator clip; does not bind in the paper's scenario when tracked
    model:                       # Section 4 of the paper; I1 = I2 = 0 means m l^2 / 4
      m1: 2.3
      m2: 0.8
      l1: 1.0
      l2: 1.0
      lc1: 0.5
      lc2: 0.5
      I1: 0.0
      I2: 0.0
      g: 9.81
    joint_damping: [0.0, 0.0]    # [N m s/rad]
    joint_friction: [0.0, 0.0]   # [N m]
    duration: 0.0                # [s] sim time, then exit; 0 = until shut down
    gui: false
    stats_file: ""               # final run statistics as JSON; "" = none
    realtime_priority: 50        # SCHED_FIFO priority of the stepping thread if permitted; 0 = normal
