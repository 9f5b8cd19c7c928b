"""Recorder (rosbag2 MCAP), bag analysis, replay and system launcher of the FTC system."""
