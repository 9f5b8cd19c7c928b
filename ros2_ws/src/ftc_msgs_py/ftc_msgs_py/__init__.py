"""The one place that names the FTC system's topics, joints, QoS and layouts.

Nodes, recorder, analysis and tools import these names; nothing else spells
a topic name. Submodules:

- :mod:`ftc_msgs_py.names`: topic, node and joint names, message types;
- :mod:`ftc_msgs_py.qos`: the QoS profile of every topic (rclpy objects and
  the plain-dict form the recorder writes into bags);
- :mod:`ftc_msgs_py.layouts`: labelled ``Float64MultiArray`` layouts
  (the controller's diagnostics) with numpy packing both ways;
- :mod:`ftc_msgs_py.convert`: JointState / command <-> numpy;
- :mod:`ftc_msgs_py.dds`: keeping DDS on this machine, free domain ids;
- :mod:`ftc_msgs_py.paths`: finding a package's share files (config, URDF).

Only :mod:`qos` and :mod:`convert` import rclpy / message packages, and only
when used, so :mod:`names`, :mod:`layouts`, :mod:`dds` stay importable
anywhere (the offline analysis reads bags without a ROS context).
"""
