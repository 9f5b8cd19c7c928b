"""The arm and its experiment, shared by the simulator and the controller.

Pure numpy (and PyYAML for scenario files); imports no ROS, no pybullet and
no controller. Modules:

- :mod:`.model`: the two-link arm of Section 4 of Lou, Wen, Shavetov (2025), eqs. 1-2;
- :mod:`.urdf`: its URDF, generated from the same numbers;
- :mod:`.expr`: the whitelist expression grammar (parsed, never executed);
- :mod:`.signals`: time signals (reference, bounds, disturbance) built from it;
- :mod:`.signal_check`: what the signals must satisfy over a horizon;
- :mod:`.start_check`: where an initial state lies against the law's domain (notes, not errors);
- :mod:`.scenario`: the scenario loader, and the paper's scenario as package data;
- :mod:`.metrics`: IAE, ISE, CE and violation counts of a trace.
"""
