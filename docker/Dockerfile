# syntax=docker/dockerfile:1
# The ftc system on a stock ROS 2 Jazzy image: ROS from apt (/opt/ros/jazzy), the
# rest of the pinned list (../requirements.txt) from PyPI, the workspace built
# with colcon. Build from the repository root (see docker/README.md):
#
#     docker build -f docker/Dockerfile -t ftc .
#
# tests/test_pins.py checks that every non-ROS requirement installed here
# carries exactly the version pinned in requirements.txt.
FROM ros:jazzy-ros-base

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive

# ROS packages and colcon from apt (rclpy and the core interfaces are already in
# the base image; common_interfaces brings sensor_msgs, std_msgs, std_srvs).
# build-essential/python3-dev: in case a pinned package has no wheel for the
# image's Python 3.12 and builds from source. Mesa/X11 libraries: the pybullet
# GUI over X11 forwarding (headless runs do not need a display).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      ros-jazzy-common-interfaces \
      ros-jazzy-rosgraph-msgs \
      ros-jazzy-rcl-interfaces \
      python3-colcon-common-extensions \
      python3-pip \
      python3-dev \
      build-essential \
      libgl1 \
      libgl1-mesa-dri \
      libglx-mesa0 \
      libx11-6 \
 && rm -rf /var/lib/apt/lists/*

# The non-ROS part of requirements.txt, same versions (ros-jazzy-* wheels and
# colcon-common-extensions come from apt above). Ubuntu 24.04 marks its Python
# as externally managed: pip installs into /usr/local beside the apt packages.
ENV PIP_BREAK_SYSTEM_PACKAGES=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python3 -m pip install --ignore-installed \
      pybullet==3.2.7 \
      pin==4.1.0 \
      numpy==2.4.6 \
      mcap==1.6.0 \
      mcap-ros2-support==0.6.0 \
      pyyaml==6.0.4 \
      matplotlib==3.11.2 \
      psutil==7.2.2 \
      pytest==9.2.0 \
      pytest-timeout==2.4.0 \
      hypothesis==6.173.2 \
      rosbags==0.11.9 \
      tqdm==4.70.1 \
      optuna==5.0.0 \
      zstandard==0.26.0 \
      lz4==4.4.5 \
      foxglove-sdk==0.30.3 \
      websockets==17.4 \
      wheel==0.48.0

WORKDIR /ftc
COPY . /ftc

# Build the workspace; scripts then run against the install space (no .venv).
RUN source /opt/ros/jazzy/setup.bash \
 && cd ros2_ws \
 && colcon build --event-handlers console_direct- \
 && chmod +x /ftc/docker/entrypoint.sh

# FTC_NO_VENV=1: scripts/_bootstrap.py uses this Python instead of making .venv.
# DDS discovery stays inside the container's host (shared/dds/README.md).
ENV FTC_NO_VENV=1 \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    MPLBACKEND=Agg

ENTRYPOINT ["/ftc/docker/entrypoint.sh"]
CMD ["python3", "scripts/start_system.py"]
