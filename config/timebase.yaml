# Node timebase: GPS time from the 1PPS edge and the receiver's time message (DESIGN.md node
# graph). ROS 2 params-file format; specs and loader: insgps_ros/params/timebase.py. The node and
# its parameters (PPS source, holdover, leap seconds) are being added with nav/timing/ and io/timing/.
timebase:
  ros__parameters: {}
