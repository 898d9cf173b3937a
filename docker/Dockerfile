# A regular ROS 2 Jazzy install building this workspace with colcon.
# NOT BUILT HERE: the development and CI machines of this project have no container engine, so
# this file has never been built or run; treat it as a starting point.
#   docker build -f docker/Dockerfile -t ftc-manipulator .
#   docker run --rm -it ftc-manipulator ros2 run manip_plant plant_node
FROM ros:jazzy

RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-numpy python3-yaml python3-matplotlib python3-pytest python3-pip \
        ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*
# Not packaged by Debian/ROS for Jazzy: install from PyPI, pinned like constraints.txt.
RUN pip3 install --break-system-packages cvxpy==1.9.3 clarabel==0.11.1 mcap==1.6.0 rosbags==0.11.9

WORKDIR /ws
COPY ros_ws/src src
RUN . /opt/ros/jazzy/setup.sh && colcon build --base-paths src

RUN printf 'source /opt/ros/jazzy/setup.bash\nsource /ws/install/setup.bash\n' >> /root/.bashrc
ENTRYPOINT ["/bin/bash", "-c", "source /opt/ros/jazzy/setup.bash && source /ws/install/setup.bash && exec \"$@\"", "--"]
CMD ["bash"]
