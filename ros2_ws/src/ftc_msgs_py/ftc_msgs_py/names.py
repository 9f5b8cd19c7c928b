"""Topic, node and joint names of the FTC system, and their message types."""

__all__ = [
    "JOINTS", "NODE_SIM", "NODE_CONTROLLER", "NODE_RECORDER",
    "TOPIC_JOINT_STATES", "TOPIC_COMMANDS", "TOPIC_CLOCK", "TOPIC_DIAGNOSTICS",
    "TOPIC_PARAMETER_EVENTS", "TOPIC_SIM_STATS", "TOPIC_CONTROLLER_STATS",
    "TOPIC_TYPES", "RECORDED_TOPICS", "TOPIC_RECORDER_STATUS", "RECORDER_STATUS_TYPE",
    "TOPIC_ROBOT_DESCRIPTION", "ROBOT_DESCRIPTION_TYPE",
]

#: Joint names, in the order of the paper's model (joint 1 at the base).
JOINTS = ("joint1", "joint2")

NODE_SIM = "arm_sim"
NODE_CONTROLLER = "ftc_controller"
NODE_RECORDER = "ftc_recorder"

#: sensor_msgs/JointState, as joint_state_broadcaster publishes it.
TOPIC_JOINT_STATES = "/joint_states"
#: std_msgs/Float64MultiArray, as effort_controllers/JointGroupEffortController takes it.
TOPIC_COMMANDS = "/effort_controller/commands"
#: rosgraph_msgs/Clock: sim time (steps * dt).
TOPIC_CLOCK = "/clock"
#: std_msgs/Float64MultiArray with the labelled layout of ``layouts.DIAGNOSTICS``.
TOPIC_DIAGNOSTICS = "/ftc_controller/diagnostics"
#: rcl_interfaces/ParameterEvent: every node's parameter changes (retunes go in the bag).
TOPIC_PARAMETER_EVENTS = "/parameter_events"
#: std_msgs/String holding a JSON object: the simulator's run statistics (1 Hz and at exit).
TOPIC_SIM_STATS = "/arm_sim/stats"
#: std_msgs/String holding a JSON object: the controller's counters (1 Hz and at exit).
TOPIC_CONTROLLER_STATS = "/ftc_controller/stats"

#: std_msgs/String holding a JSON object: the recorder's matched publishers and message counts
#: per topic (2 Hz and at exit). Not itself recorded (not in TOPIC_TYPES).
TOPIC_RECORDER_STATUS = "/ftc_recorder/status"
RECORDER_STATUS_TYPE = "std_msgs/msg/String"

#: std_msgs/String: the URDF the simulator loaded, published once, reliable and transient
#: local (as robot_state_publisher does; ``qos.robot_description_profile``): a controller
#: started later still receives it. Not recorded (not in TOPIC_TYPES) (issue 17).
TOPIC_ROBOT_DESCRIPTION = "/robot_description"
ROBOT_DESCRIPTION_TYPE = "std_msgs/msg/String"

#: ROS type name of every topic above (the form rosbag2 writes in metadata).
TOPIC_TYPES = {
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_COMMANDS: "std_msgs/msg/Float64MultiArray",
    TOPIC_CLOCK: "rosgraph_msgs/msg/Clock",
    TOPIC_DIAGNOSTICS: "std_msgs/msg/Float64MultiArray",
    TOPIC_PARAMETER_EVENTS: "rcl_interfaces/msg/ParameterEvent",
    TOPIC_SIM_STATS: "std_msgs/msg/String",
    TOPIC_CONTROLLER_STATS: "std_msgs/msg/String",
}

#: What the recorder records by default: every topic of the system.
RECORDED_TOPICS = tuple(TOPIC_TYPES)
