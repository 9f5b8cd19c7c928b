#!/usr/bin/env bash
# Source ROS (apt) and the colcon-built workspace, then run the command.
set -eo pipefail
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /ftc/ros2_ws/install/setup.bash
cd /ftc
exec "$@"
