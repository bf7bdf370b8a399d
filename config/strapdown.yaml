# Strapdown mechanization in the e frame (insgps_ros/nav/strapdown.py). ROS 2 params-file format.
mechanization:
  ros__parameters:
    coning_sculling: true   # two-interval coning/sculling terms; negligible for vehicles at 64 Hz
                            # (benchmarks/results/ins.json), they matter under vibration
