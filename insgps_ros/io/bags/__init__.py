"""ROS 2 bags through rosbags: recording, robust reading, the project's typestore.

    recorder   BagRecorder: serialized messages -> rosbag2 folder (MCAP default, SQLite 3), splits
    reader     open_bag: messages of a bag, also one cut short (recorder killed) or split
    typestore  the ROS 2 Jazzy typestore extended with insgps_msgs
"""

from insgps_ros.io.bags.errors import BagError
from insgps_ros.io.bags.recorder import BagRecorder, RecorderSettings, TopicQos

__all__ = ["BagError", "BagRecorder", "RecorderSettings", "TopicQos"]
