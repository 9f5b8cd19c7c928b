# Defaults of the arm_sim node: generated from arm_sim/parameters.yaml by
#   python -m arm_sim.params
# (do not edit; a test fails when this file is stale). Use:
#   python -m arm_sim.node --ros-args --params-file arm_sim.yaml
arm_sim:
  ros__parameters:
    # joint names, base joint first: order of /joint_states and of command data
    joints: ["joint1", "joint2"]
    # the robot: '' for the two-link arm of the model.* parameters, else a URDF file or a path inside pybullet_data (kuka_iiwa/model.urdf), loaded by the system.md rules (issue 17). With a robot file, joints [] selects every revolute joint, torque_limit [] (or the two-link default for n != 2) the URDF's effort limits, and initial.q/dq need one value per joint
    robot_file: ""
    # physics and publishing rate; one pybullet step of 1/rate_hz per JointState (0 < r <= 10000) [Hz]
    rate_hz: 1000.0
    # 'realtime': steps paced by the wall clock, latest command held; 'lockstep': each step waits for the command answering the previous state (deterministic)
    clock: "realtime"
    # zero torque once no valid command came for this long, counted in sim steps in both clocks; 0 disables. 0.1 s: a controller stall of 50-80 ms on this loaded 2-core machine turned into zero torque at 0.05 s and lost the arm (docs/timing_model.md) [s]
    command_timeout: 0.1
    # what the arm does once the command is older than command_timeout. 'zero': zero torque (the arm falls; the default, as before). 'brake': a holding brake, as an arm's brakes engage on a communication loss: each joint held at zero velocity by pybullet's velocity motor (VELOCITY_CONTROL, target 0) with its force limited to torque_limit -- the constraint solver holds the joint where it is, against gravity and the disturbance up to that torque, stable at any step size (a large damping torque in explicit torque control would need c dt / M < 2 and would still creep under gravity); released at the next valid command
    command_timeout_action: "zero"
    # lockstep only: wall time to wait for the answer to a state before stepping with the held command (counted); 0 waits forever [s]
    lockstep_timeout: 0.5
    # before state 0, wait up to this long for a controller (a node publishing commands and reading JointStates) with every JointState and /clock reader and command writer in the graph matched (counted from ~/start with wait_for_start); then start anyway. 0 starts at once [s]
    wait_for_controller: 10.0
    # do not start by itself: wait (without limit) for a call of ~/start (std_srvs/Trigger), the launcher's start signal; the run then starts as soon as the controller has matched (wait_for_controller)
    wait_for_start: false
    # before state 0, wait (as wait_for_controller) for at least this many matched /joint_states readers: the launcher passes 2 with its recorder, whose reader this node's graph may not show yet when the controller's does (>= 1)
    wait_for_readers: 1
    # realtime: the clock starts at the controller's answer to state 0, or after this long without one; keep it below the controller's stale_timeout. 0 starts the clock at once [s]
    first_answer_timeout: 0.25
    # d(t) added to the commanded torque, one expression per joint or one for all (whitelist grammar); [] for none. Default: Section 4 of the paper [N m]
    disturbance: ["0.5*sin(t) + 0.7*cos(t)", "0.5*cos(t) + 0.4*sin(t)"]
    initial:
      # initial joint positions (default: the scenario's) [rad]
      q: [0.2, 0.1]
      # initial joint velocities (default: the scenario's) [rad/s]
      dq: [0.4, 0.5]
    # actuator limit per joint: commands are clipped to +-limit (counted). Above the paper's rated [20, 5], which only scale CE; does not bind in the paper's scenario under a tracking controller [N m]
    torque_limit: [60.0, 30.0]
    model:
      # link 1 mass [kg]
      m1: 2.3
      # link 2 mass [kg]
      m2: 0.8
      # link 1 length [m]
      l1: 1.0
      # link 2 length [m]
      l2: 1.0
      # joint 1 to link 1 centroid [m]
      lc1: 0.5
      # joint 2 to link 2 centroid [m]
      lc2: 0.5
      # link 1 inertia about its centroid (axis parallel to the joints); 0 = m1 l1^2 / 4 [kg m^2]
      I1: 0.0
      # link 2 inertia about its centroid; 0 = m2 l2^2 / 4 [kg m^2]
      I2: 0.0
      # gravity (acts along -z; q = 0 is horizontal) [m/s^2]
      g: 9.81
    # viscous joint damping (pybullet jointDamping); the paper's plant has none [N m s/rad]
    joint_damping: [0.0, 0.0]
    # Coulomb joint friction (pybullet velocity motor, target 0); the paper's plant has none [N m]
    joint_friction: [0.0, 0.0]
    # stop and exit cleanly after this much sim time; 0 runs until shut down [s]
    duration: 0.0
    # open the pybullet GUI (needs a display)
    gui: false
    # write the final run statistics as JSON to this path at shutdown; '' = none
    stats_file: ""
    # SCHED_FIFO priority (1-99) of the stepping thread (realtime clock) and, with realtime_dds, of the executor's thread and the Fast DDS threads, with memory locked, when the OS permits (a refusal is logged: thread, call, errno; normal scheduling); 50 as ros2_control's controller_manager; 0 keeps the normal scheduler
    realtime_priority: 50
    # with realtime_priority > 0, the executor's thread (command reception) and the Fast DDS threads run SCHED_FIFO at that priority too, memory locked, as the controller's; false: the stepping thread alone
    realtime_dds: true
