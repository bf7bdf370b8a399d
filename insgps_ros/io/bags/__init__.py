"""ROS 2 bags through rosbags: a typestore that knows the project's messages."""
