"""Reading ROS 1 / ROS 2 bags through rosbags: opening, recovery, stream roles, fingerprints."""
