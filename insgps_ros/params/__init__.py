"""Parameter files: ROS 2 params-file YAML validated against declared specifications.

    spec   ParamSpec, load_params, ConfigError, the shipped config folder
    gnss   config/gnss.yaml: the GPS core (nodes gnss, gnss_simulation)
    imu    config/motionpak.yaml, compensation.yaml, strapdown.yaml, alignment.yaml
"""
