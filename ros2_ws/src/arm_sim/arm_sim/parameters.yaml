# arm_sim's parameters (the schema as data; arm_scenario.spec reads it).
# All are read-only. Edit here, then: python -m arm_sim.params
parameters:
  joints:
    type: string array
    default: ["joint1", "joint2"]
    description: "joint names, base joint first: order of /joint_states and of command data"
  robot_file:
    type: string
    default: ""
    description: "the robot: '' for the two-link arm of the model.* parameters, else a URDF file or a path inside pybullet_data (kuka_iiwa/model.urdf), loaded by the system.md rules (issue 17). With a robot file, joints [] selects every revolute joint, torque_limit [] (or the two-link default for n != 2) the URDF's effort limits, and initial.q/dq need one value per joint"
  rate_hz:
    type: double
    scenario: rate_hz
    description: "physics and publishing rate; one pybullet step of 1/rate_hz per JointState (0 < r <= 10000)"
    unit: "Hz"
  clock:
    type: string
    default: "realtime"
    description: "'realtime': steps paced by the wall clock, latest command held; 'lockstep': each step waits for the command answering the previous state (deterministic)"
  command_timeout:
    type: double
    default: 0.1
    description: "zero torque once no valid command came for this long, counted in sim steps in both clocks; 0 disables. 0.1 s: a controller stall of 50-80 ms on this loaded 2-core machine turned into zero torque at 0.05 s and lost the arm (docs/timing_model.md)"
    unit: "s"
  command_timeout_action:
    type: string
    default: "zero"
    description: "what the arm does once the command is older than command_timeout. 'zero': zero torque (the arm falls; the default, as before). 'brake': a holding brake, as an arm's brakes engage on a communication loss: each joint held at zero velocity by pybullet's velocity motor (VELOCITY_CONTROL, target 0) with its force limited to torque_limit -- the constraint solver holds the joint where it is, against gravity and the disturbance up to that torque, stable at any step size (a large damping torque in explicit torque control would need c dt / M < 2 and would still creep under gravity); released at the next valid command"
  lockstep_timeout:
    type: double
    default: 0.5
    description: "lockstep only: wall time to wait for the answer to a state before stepping with the held command (counted); 0 waits forever"
    unit: "s"
  wait_for_controller:
    type: double
    default: 10.0
    description: "before state 0, wait up to this long for a controller (a node publishing commands and reading JointStates) with every JointState and /clock reader and command writer in the graph matched (counted from ~/start with wait_for_start); then start anyway. 0 starts at once"
    unit: "s"
  wait_for_start:
    type: bool
    default: false
    description: "do not start by itself: wait (without limit) for a call of ~/start (std_srvs/Trigger), the launcher's start signal; the run then starts as soon as the controller has matched (wait_for_controller)"
  wait_for_readers:
    type: integer
    default: 1
    description: "before state 0, wait (as wait_for_controller) for at least this many matched /joint_states readers: the launcher passes 2 with its recorder, whose reader this node's graph may not show yet when the controller's does (>= 1)"
  first_answer_timeout:
    type: double
    default: 0.25
    description: "realtime: the clock starts at the controller's answer to state 0, or after this long without one; keep it below the controller's stale_timeout. 0 starts the clock at once"
    unit: "s"
  disturbance:
    type: string array
    scenario: disturbance
    description: "d(t) added to the commanded torque, one expression per joint or one for all (whitelist grammar); [] for none. Default: Section 4 of the paper"
    unit: "N m"
  initial.q:
    type: double array
    scenario: initial.q
    description: "initial joint positions (default: the scenario's)"
    unit: "rad"
  initial.dq:
    type: double array
    scenario: initial.dq
    description: "initial joint velocities (default: the scenario's)"
    unit: "rad/s"
  torque_limit:
    type: double array
    default: [60.0, 30.0]
    description: "actuator limit per joint: commands are clipped to +-limit (counted). Above the paper's rated [20, 5], which only scale CE; does not bind in the paper's scenario under a tracking controller"
    unit: "N m"
  model.m1:
    type: double
    scenario: model.m1
    description: "link 1 mass"
    unit: "kg"
  model.m2:
    type: double
    scenario: model.m2
    description: "link 2 mass"
    unit: "kg"
  model.l1:
    type: double
    scenario: model.l1
    description: "link 1 length"
    unit: "m"
  model.l2:
    type: double
    scenario: model.l2
    description: "link 2 length"
    unit: "m"
  model.lc1:
    type: double
    scenario: model.lc1
    description: "joint 1 to link 1 centroid"
    unit: "m"
  model.lc2:
    type: double
    scenario: model.lc2
    description: "joint 2 to link 2 centroid"
    unit: "m"
  model.I1:
    type: double
    scenario: model.I1
    default: 0.0
    description: "link 1 inertia about its centroid (axis parallel to the joints); 0 = m1 l1^2 / 4"
    unit: "kg m^2"
  model.I2:
    type: double
    scenario: model.I2
    default: 0.0
    description: "link 2 inertia about its centroid; 0 = m2 l2^2 / 4"
    unit: "kg m^2"
  model.g:
    type: double
    scenario: model.g
    description: "gravity (acts along -z; q = 0 is horizontal)"
    unit: "m/s^2"
  joint_damping:
    type: double array
    default: [0.0, 0.0]
    description: "viscous joint damping (pybullet jointDamping); the paper's plant has none"
    unit: "N m s/rad"
  joint_friction:
    type: double array
    default: [0.0, 0.0]
    description: "Coulomb joint friction (pybullet velocity motor, target 0); the paper's plant has none"
    unit: "N m"
  duration:
    type: double
    default: 0.0
    description: "stop and exit cleanly after this much sim time; 0 runs until shut down"
    unit: "s"
  gui:
    type: bool
    default: false
    description: "open the pybullet GUI (needs a display)"
  stats_file:
    type: string
    default: ""
    description: "write the final run statistics as JSON to this path at shutdown; '' = none"
  realtime_priority:
    type: integer
    default: 50
    description: "SCHED_FIFO priority (1-99) of the stepping thread (realtime clock) and, with realtime_dds, of the executor's thread and the Fast DDS threads, with memory locked, when the OS permits (a refusal is logged: thread, call, errno; normal scheduling); 50 as ros2_control's controller_manager; 0 keeps the normal scheduler"
  realtime_dds:
    type: bool
    default: true
    description: "with realtime_priority > 0, the executor's thread (command reception) and the Fast DDS threads run SCHED_FIFO at that priority too, memory locked, as the controller's; false: the stepping thread alone"
